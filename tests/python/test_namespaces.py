"""Two arms on one graph: srs_sim + armangle_node started in /left and in
/right with nothing but `-r __ns:=...`.

- Every topic of an arm is in its namespace: the two arms share no topic
  but /diagnostics, /rosout, /parameter_events and the transform tree
  (/tf, /tf_static), and their statuses on
  /diagnostics carry the namespace (`left/armangle_node`).
- No topic in the graph has two types (no `/clock` of the wrong type).
- Both nodes command their arm at the full rate: at least 99 % of the
  periods the platform left each node arrive here (as test_rate judges one
  arm), counted at this receiver.
- A target on /left/target_pose moves the left arm onto it and leaves the
  right arm's joints where they were, and the reverse.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import kin
import poses
from rosprobe import decode_float64_multi_array, decode_joint_state, node_proc, sim_proc, wait_until

ARMS = ("left", "right")
# /tf and /tf_static: one transform tree for every robot, as tf2_ros has it
# (absolute names; a robot's frames differ by their names, not by topic).
SHARED_OK = {"/diagnostics", "/rosout", "/parameter_events", "/tf", "/tf_static"}
RATE_WINDOW_S = 5.0
RATE_REQUIRED = 0.99
# The arm that gets no target must not move at all (noise-free simulator).
STILL_TOL_RAD = 1e-9


class ArmWatch:
    """Raw, executor-free reception of one arm's commands and joint states
    (the 1 kHz streams cost too much through rclpy's executor)."""

    def __init__(self, node, ns):
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        deep_be = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
        self.ns = ns
        self.cmd_sub = node.create_subscription(Float64MultiArray, f"/{ns}/forward_position_controller/commands",
                                                lambda m: None, deep, raw=True)
        self.js_sub = node.create_subscription(JointState, f"/{ns}/joint_states", lambda m: None, deep_be, raw=True)
        self.lock = threading.Lock()
        self.cmd_times: list[float] = []
        self.last_cmd = None
        self.last_js = None
        self.js_count = 0
        self.target_pub = node.create_publisher(PoseStamped, f"/{ns}/target_pose",
                                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))

    def poll(self) -> int:
        n = 0
        for sub, kind in ((self.cmd_sub, "cmd"), (self.js_sub, "js")):
            while True:
                with sub.handle:
                    r = sub.handle.take_message(sub.msg_type, True)
                if r is None:
                    break
                n += 1
                t = time.monotonic()
                if kind == "cmd":
                    q = decode_float64_multi_array(r[0])
                    with self.lock:
                        self.cmd_times.append(t)
                        self.last_cmd = q
                else:
                    _, names, pos = decode_joint_state(r[0])
                    if names == kin.JOINT_NAMES and len(pos) == 7:
                        with self.lock:
                            self.last_js = np.array(pos)
                            self.js_count += 1
        return n

    def commands_between(self, t0, t1) -> int:
        with self.lock:
            return sum(1 for t in self.cmd_times if t0 <= t < t1)

    def q(self):
        with self.lock:
            return None if self.last_js is None else self.last_js.copy()

    def publish_target(self, q_goal):
        r, p = kin.fk(q_goal)
        qx, qy, qz, qw = kin.quat_from_matrix(r)
        m = PoseStamped()
        m.header.frame_id = "world"
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
            float(qx), float(qy), float(qz), float(qw))
        self.target_pub.publish(m)


@pytest.fixture(scope="module")
def arms(probe):
    procs = []
    for ns in ARMS:
        procs.append(sim_proc("-r", f"__ns:=/{ns}", log_name=f"namespaces-{ns}-srs_sim"))
        procs.append(node_proc("-r", f"__ns:=/{ns}", log_name=f"namespaces-{ns}-armangle_node"))
    node = rclpy.create_node("armangle_namespace_probe")
    watch = {ns: ArmWatch(node, ns) for ns in ARMS}
    stop = threading.Event()

    def poll():
        while not stop.is_set():
            if sum(w.poll() for w in watch.values()) == 0:
                time.sleep(0.002)

    th = threading.Thread(target=poll, name="namespace-poll", daemon=True)
    th.start()
    try:
        for p in procs:
            p.start()
        for ns in ARMS:
            wait_until(lambda: watch[ns].js_count > 50, 20, what=f"/{ns}/joint_states")
            probe.wait_diag(lambda d: d.state == "holding: no target yet", 20, name=f"{ns}/armangle_node")
        yield probe, procs, watch
    finally:
        stop.set()
        th.join(timeout=5)
        for p in procs:
            p.stop()
        node.destroy_node()


def _topics_of(probe, name, ns):
    g = probe.node
    pubs = {t for t, _ in g.get_publisher_names_and_types_by_node(name, ns)}
    subs = {t for t, _ in g.get_subscriber_names_and_types_by_node(name, ns)}
    return pubs | subs


def test_each_arm_has_its_own_topics(arms):
    probe, procs, _ = arms
    want = {(n, f"/{ns}") for n in ("armangle_node", "srs_sim") for ns in ARMS}
    try:
        t_g = time.monotonic()
        wait_until(lambda: want <= probe.node_names(), 20, what="the four nodes in the graph")
        print(f"graph complete after {time.monotonic() - t_g:.1f} s")
    except AssertionError as e:
        raise AssertionError(f"{e}: the graph has {sorted(probe.node_names())}") from None
    topics = {}
    for ns in ARMS:
        def complete():
            t = _topics_of(probe, "armangle_node", f"/{ns}") | _topics_of(probe, "srs_sim", f"/{ns}")
            return t if {f"/{ns}/joint_states", f"/{ns}/forward_position_controller/commands",
                         f"/{ns}/target_pose", f"/{ns}/armangle_node/arm_angle"} <= t else None
        topics[ns] = wait_until(complete, 10, what=f"the /{ns} endpoints")
    shared = topics["left"] & topics["right"]
    print(f"left: {sorted(topics['left'])}\nright: {sorted(topics['right'])}\nshared: {sorted(shared)}")
    assert shared <= SHARED_OK, f"topics shared by the two arms: {sorted(shared - SHARED_OK)}"
    for ns in ARMS:
        own = topics[ns] - SHARED_OK
        outside = {t for t in own if not t.startswith(f"/{ns}/")}
        assert not outside, f"/{ns} arm's topics outside its namespace: {sorted(outside)}"
    for p in procs:
        assert p.alive(), f"{p.name} exited:\n{p.log_tail()}"


def test_no_topic_has_two_types(arms):
    probe, _, _ = arms
    time.sleep(1.0)
    multi = {name: types for name, types in probe.node.get_topic_names_and_types() if len(types) > 1}
    assert not multi, f"topics with more than one type: {multi}"
    for ns in ARMS:
        for name in ("armangle_node", "srs_sim"):
            assert "/clock" not in _topics_of(probe, name, f"/{ns}"), f"/{ns}/{name} has a /clock endpoint"


def test_both_arms_commanded_at_full_rate(arms):
    probe, _, watch = arms
    d0 = {ns: probe.next_diag(timeout=5, name=f"{ns}/armangle_node") for ns in ARMS}
    time.sleep(RATE_WINDOW_S)
    d1 = {ns: probe.next_diag(timeout=5, name=f"{ns}/armangle_node") for ns in ARMS}
    for ns in ARMS:
        a, b = d0[ns], d1[ns]
        delta = lambda k: b.f(k) - a.f(k)
        cycles, lost_platform, lost_own = delta("cycle"), delta("slots_lost_platform"), delta("slots_lost_own")
        slots = cycles + lost_platform + lost_own
        available = slots - lost_platform
        n = watch[ns].commands_between(a.t, b.t)
        print(f"/{ns}: {slots:.0f} slots over {slots * 1e-3:.2f} s, {lost_platform:.0f} lost to the platform, "
              f"{lost_own:.0f} to own overruns, {n} commands received = {100 * n / available:.2f} % of the "
              f"available ({n / (slots * 1e-3):.1f}/s)")
        assert slots > 0.9 * 1000 * (b.t - a.t), f"/{ns}: the node ran {slots} slots in {b.t - a.t:.2f} s"
        assert n >= RATE_REQUIRED * available, f"/{ns}: {n} commands received of {available:.0f} available slots"


@pytest.mark.parametrize("moved,still", [("left", "right"), ("right", "left")])
def test_a_target_moves_only_its_own_arm(arms, moved, still):
    probe, procs, watch = arms
    q_still = watch[still].q()
    received0 = probe.wait_diag(lambda d: True, 5, name=f"{still}/armangle_node").f("targets_received")
    q_goal = poses.rad(poses.TOUR_DEG[1] if moved == "left" else poses.TOUR_DEG[2])
    r_t, p_t = kin.fk(q_goal)
    deadline = time.monotonic() + 40.0
    err = (math.inf, math.inf)
    while time.monotonic() < deadline:
        watch[moved].publish_target(q_goal)
        time.sleep(0.05)
        q = watch[moved].q()
        err = kin.pose_error(q, r_t, p_t)
        if err[0] < 1e-3 and err[1] < math.radians(0.1):
            break
    assert err[0] < 1e-3 and err[1] < math.radians(0.1), f"/{moved} arm not on its target: {err}"
    time.sleep(0.5)
    drift = float(np.max(np.abs(watch[still].q() - q_still)))
    print(f"/{moved} on its target (pos {err[0] * 1e3:.3f} mm, rot {math.degrees(err[1]):.4f} deg); "
          f"/{still} moved {math.degrees(drift):.2e} deg")
    assert drift <= STILL_TOL_RAD, f"/{still} arm moved by {math.degrees(drift)} deg"
    d = probe.wait_diag(lambda d: True, 5, name=f"{still}/armangle_node")
    assert d.f("targets_received") == received0, f"/{still} node received the /{moved} targets"
    for ns in ARMS:
        s = probe.wait_diag(lambda d: True, 5, name=f"{ns}/srs_sim")
        assert s.f("limit_violations") == 0, f"/{ns}/srs_sim counted violations: {s.values}"
    for p in procs:
        assert p.alive(), f"{p.name} exited:\n{p.log_tail()}"
