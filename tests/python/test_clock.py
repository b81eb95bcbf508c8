"""Simulated time: armangle_node started with `use_sim_time:=true`.

- It subscribes /clock as rosgraph_msgs/msg/Clock, and /clock has no
  other type in the graph.
- Its headers (here /diagnostics) carry the time of /clock, not the wall
  clock.
- Target stamps are judged by that time: a target stamped with the current
  simulated time is tracked, one stamped 2 s of simulated time earlier
  (older than target_timeout_s) is refused and counted as rejected_stale.
"""

import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

import kin
import poses
from rosprobe import wait_until

NODE_ARGS = ["-p", "use_sim_time:=true", "-p", "target_timeout_s:=0.5"]
SIM_T0_S = 1000.0


@pytest.fixture(scope="module")
def sim_clock(probe):
    """Publishes /clock at 100 Hz: SIM_T0_S plus the time since start."""
    pub = probe.node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    t0 = time.monotonic()
    stop = threading.Event()

    def now_s():
        return SIM_T0_S + time.monotonic() - t0

    def run():
        while not stop.is_set():
            m = Clock()
            m.clock.sec, m.clock.nanosec = divmod(int(now_s() * 1e9), 1_000_000_000)
            pub.publish(m)
            time.sleep(0.01)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    yield now_s
    stop.set()
    th.join(2)
    probe.node.destroy_publisher(pub)


@pytest.fixture
def sim_stamps(probe, sim_clock):
    """The probe's targets stamped with the simulated time."""
    probe.stamp_clock = sim_clock
    yield
    probe.stop_stream()
    probe.stamp_clock = None
    probe.stamp_age_s = 0.0


def test_clock_subscribed_with_its_type(probe, sim_clock, stack):
    def clock_types():
        return dict(probe.node.get_subscriber_names_and_types_by_node("armangle_node", "/")).get("/clock")

    types = wait_until(clock_types, 10, what="the node's /clock subscription")
    assert types == ["rosgraph_msgs/msg/Clock"], types
    multi = {n: t for n, t in probe.node.get_topic_names_and_types() if len(t) > 1}
    assert not multi, f"topics with more than one type: {multi}"


def test_headers_carry_the_simulated_time(probe, sim_clock, stack):
    node = rclpy.create_node("armangle_clock_probe")
    stamps = []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: stamps.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                                      sim_clock(), [s.name for s in m.status])),
                             QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE))
    try:
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
    ours = [(st, now) for st, now, names in stamps if "armangle_node" in names]
    print(f"node diagnostics (stamp, sim now): {[(round(a, 3), round(b, 3)) for a, b in ours]}")
    assert ours, "no diagnostics from armangle_node"
    for st, now in ours:
        # stamped by the latest /clock sample (10 ms apart), received after
        assert now - 1.0 < st <= now + 0.02, f"stamp {st} is not the simulated time {now}"


def test_target_stamps_judged_by_the_simulated_time(probe, sim_stamps, stack):
    q = poses.rad(poses.TOUR_DEG[0])
    t = time.monotonic()
    probe.stream_q(q)
    probe.wait_state("tracking", timeout=5, after=t)
    stack.wait_settled_on(*kin.fk(q), timeout=40, require_still=False)
    d0 = probe.next_diag()
    before = d0.f("rejected_stale")
    assert before == 0, f"targets stamped with the simulated time were refused: {d0.values}"
    probe.stamp_age_s = 2.0
    d = probe.wait_state("holding: stale target", timeout=3, after=d0.t + 1e-6)
    assert d.f("rejected_stale") > before, f"rejected_stale: {before} -> {d.f('rejected_stale')}"
    probe.stamp_age_s = 0.0
    probe.wait_state("tracking", timeout=5, after=d.t + 1e-6)
