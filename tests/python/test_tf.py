"""Targets in any TF frame, and the robot from the robot_description topic.

- Static transforms world -> table -> camera are published with
  `armangle tf-static` (transient local) before the node starts; a
  trajectory of targets published in `camera` is tracked as the same poses
  in `world`: FK (numpy) of every settled command is on the world pose
  within 1e-6 m / 1e-6 rad, with stamps now and zero.
- A target in an unknown frame does not move the arm and is counted
  (`rejected_frame`), with its reason in the log.
- A moving transform world -> mover on /tf at 10 Hz (`armangle tf-moving`,
  constant velocity, so that interpolation between samples is exact): a
  target in `mover`, computed by the test for its stamp (now, or 0.35 s
  ago), lands on one world pose within 1e-6 m only if the node looks the
  transform up at the target's stamp.
- The node started with `robot:=robot_description` and only a URDF on that
  topic (the iiwa 14 fixture, published by the test, transient local, before
  and after the node starts, the topic remapped in the second case) tracks
  the oracle poses exactly as the preset does: from the same start (srs_sim
  anew at home), FK of its settled commands is on each pose within 1e-6 and
  they equal the preset node's within 1e-6 rad.
"""

import math
import time

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

import kin
import poses
from conftest import Stack
from rosprobe import BIN, REPO, Proc, node_proc, wait_until
from trajectories import PoseTrajectory

EXACT_M = 1e-6
EXACT_RAD = 1e-6
# Static frames: (xyz [m], rpy [rad]) of the child in the parent.
WORLD_TABLE = ((0.3, -0.2, 0.05), (0.0, 0.0, 0.7))
TABLE_CAMERA = ((0.1, 0.4, 0.9), (2.5, 0.3, -1.0))
# The moving frame: pose at T0, linear [m/s] and angular [rad/s] velocity
# in world.
MOVER = ((0.2, 0.1, 0.3), (0.1, 0.2, 0.3))
MOVER_V = np.array([0.02, -0.01, 0.005])
MOVER_W = np.array([0.02, -0.03, 0.05])
URDF_FIXTURE = REPO / "tests" / "fixtures" / "urdf" / "iiwa14.urdf"


def rpy_matrix(r, p, y):
    return kin.rot_z(y) @ kin.rot_y(p) @ kin.rot_x(r)


def homog(xyz, rpy):
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*rpy)
    t[:3, 3] = xyz
    return t


def pose_h(r, p):
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = p
    return t


T_WORLD_CAMERA = homog(*WORLD_TABLE) @ homog(*TABLE_CAMERA)


def t_world_mover(t0_ns, t_ns):
    dt = (t_ns - t0_ns) * 1e-9
    t = homog(*MOVER)
    t[:3, :3] = kin.matrix_from_rotvec(MOVER_W * dt) @ t[:3, :3]
    t[:3, 3] = t[:3, 3] + MOVER_V * dt
    return t


def fields(t):
    return t[:3, 3].copy(), kin.quat_from_matrix(t[:3, :3])


def csv(v):
    return ",".join(f"{x:.17g}" for x in v)


def armangle(*args, log_name):
    return Proc("armangle", [str(BIN / "armangle"), *args], log_name)


@pytest.fixture(scope="module")
def stack(request, probe):
    """srs_sim + armangle_node (the preset), with the static frames
    published before the node starts and the moving frame on /tf."""
    t0_ns = (time.time_ns() // 10**9) * 10**9
    pubs = [
        armangle("tf-static", "--parent", "world", "--child", "table", "--xyz", csv(WORLD_TABLE[0]),
                 "--rpy", csv(WORLD_TABLE[1]), log_name="test_tf-static-table"),
        armangle("tf-static", "--parent", "table", "--child", "camera", "--xyz", csv(TABLE_CAMERA[0]),
                 "--rpy", csv(TABLE_CAMERA[1]), log_name="test_tf-static-camera"),
        armangle("tf-moving", "--parent", "world", "--child", "mover", "--xyz", csv(MOVER[0]),
                 "--rpy", csv(MOVER[1]), "--velocity", csv(MOVER_V), "--angular-velocity", csv(MOVER_W),
                 "--rate-hz", "10", "--start-time-s", str(t0_ns // 10**9), log_name="test_tf-moving"),
    ]
    s = Stack(probe, tag="test_tf")
    s.tf_t0_ns = t0_ns
    s.tf_pubs = pubs
    request.node._armangle_stack = s
    try:
        for p in pubs:
            p.start()
        time.sleep(1.0)  # the statics are out before the node starts
        for p in pubs:
            assert p.alive(), f"{p.argv} exited ({p.returncode()}):\n{p.log_tail()}"
        s.start()
        yield s
    finally:
        probe.stop_stream()
        s.stop()
        for p in pubs:
            p.stop()


@pytest.fixture(scope="module")
def start_q(stack, probe):
    probe.stream_q(probe.current_q())
    probe.wait_state("tracking", timeout=5)
    q = poses.rad(poses.TOUR_DEG[0])
    stack.go_to(q)
    return q


def settled_commands(probe, r_t, p_t, window_s=0.5, timeout=20.0):
    """Wait until every command of the last window_s has FK on (r_t, p_t)
    within EXACT_M / EXACT_RAD; the worst errors if not."""
    deadline = time.monotonic() + timeout
    worst = None
    while time.monotonic() < deadline:
        time.sleep(0.1)
        cmds = [q for _, q in probe.commands.since(time.monotonic() - window_s)]
        if len(cmds) < 0.5 * 1000 * window_s:
            continue
        errs = [kin.pose_error(q, r_t, p_t) for q in cmds[::5]]
        worst = (max(e[0] for e in errs), max(e[1] for e in errs))
        if worst[0] < EXACT_M and worst[1] < EXACT_RAD:
            return np.array(cmds), worst
    d = probe.last_diag()
    raise AssertionError(f"commands not on the target within {timeout}s: worst (m, rad) {worst}; "
                         f"diag {None if d is None else (d.message, d.values.get('rejected_frame'))}")


def test_node_subscribes_tf_and_tf_static(probe, stack):
    want = {"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage"}

    def subs():
        eps = dict(probe.node.get_subscriber_names_and_types_by_node("armangle_node", "/"))
        return all(t in eps.get(n, []) for n, t in want.items())

    wait_until(subs, 10, what="armangle_node subscribed to /tf and /tf_static")


def test_camera_frame_targets_tracked_as_world(probe, stack, start_q):
    q_b = poses.rad(poses.TOUR_DEG[1])
    r_b, p_b = kin.fk(q_b)
    # world run: A -> B, settled on B
    stack.go_to(q_b)
    cmds_world, err_world = settled_commands(probe, r_b, p_b)
    # camera run: B -> A -> B along the same trajectories, every target in camera
    t_camera_world = np.linalg.inv(T_WORLD_CAMERA)
    for q_from, q_to, stamp in ((q_b, start_q, None), (start_q, q_b, 0)):
        traj = PoseTrajectory.between_configs(q_from, q_to)
        t0 = time.monotonic()

        def fn(t, traj=traj, t0=t0, stamp=stamp):
            r, p = traj.pose_at(t - t0)
            p_c, q_c = fields(t_camera_world @ pose_h(r, p))
            return (p_c, q_c, "camera") if stamp is None else (p_c, q_c, "camera", stamp)

        probe.stream_target(fn)
        time.sleep(traj.duration)
        stack.wait_settled_on(*kin.fk(q_to), timeout=20)
    cmds_cam, err_cam = settled_commands(probe, r_b, p_b)
    dq = np.abs(cmds_cam[-1] - cmds_world[-1]).max()
    print(f"FK of the commands vs the world pose: world run {err_world}, camera run {err_cam} (m, rad); "
          f"settled commands differ by {dq:.2e} rad")
    d = probe.next_diag()
    assert d.state == "tracking", d.values
    assert d.f("rejected_frame") == 0, d.values
    stack.assert_sim_clean()


def test_unknown_frame_does_not_move_the_arm_and_is_counted(probe, stack, start_q):
    q = probe.current_q()
    probe.stream_q(q)
    stack.wait_settled_on(*kin.fk(q), timeout=20)
    d0 = probe.next_diag()
    t0 = time.monotonic()
    # a reachable pose elsewhere: were it taken as world, the arm would go there
    p, qv = kin.pose_msg_fields(poses.rad(poses.TOUR_DEG[2]))
    probe.stream_static(p, qv, frame="nowhere")
    time.sleep(2.0)
    t1 = time.monotonic()
    d = probe.wait_diag(lambda d: True, 3, after=t1)
    cmds = np.array([c for _, c in probe.commands.since(t0, t1)])
    assert len(cmds) > 1000, f"only {len(cmds)} commands"
    moved = np.ptp(cmds, axis=0).max()
    assert moved < 1e-9, f"the arm moved by {math.degrees(moved):.4f} deg on a target in an unknown frame"
    n = d.f("rejected_frame") - d0.f("rejected_frame")
    assert n > 100, f"rejected_frame grew by {n} in 2 s at 100 Hz: {d.values}"
    log = stack.node.log_path.read_text(errors="replace")
    assert "no transform from the target frame 'nowhere' into the base frame 'world'" in log
    # throttled: about one line per second (the stream has run about 3 s)
    lines = log.count("no transform from the target frame 'nowhere'")
    assert 1 <= lines <= 5, f"{lines} log lines for about 3 s of rejected targets"
    t = time.monotonic()
    probe.stream_q(q)
    probe.wait_state("tracking", timeout=5, after=t)
    stack.assert_sim_clean()


@pytest.mark.parametrize("stamp", ["now", "past"])
def test_moving_frame_looked_up_at_the_stamp(probe, stack, start_q, stamp):
    """The world pose is fixed; its coordinates in `mover` change with the
    stamp. Only a lookup at the stamp puts the commands on the world pose:
    the latest transform instead is off by up to 0.1 s (now) or 0.35 s
    (past) of motion, 2 mm / 8 mm."""
    q = poses.rad(poses.TOUR_DEG[3])
    stack.go_to(q)
    r_w, p_w = kin.fk(q)
    t_goal = pose_h(r_w, p_w)
    t0_ns = stack.tf_t0_ns

    def fn(t):
        # (a stamp older than target_timeout_s, 0.5 s, would be refused as stale)
        s = time.time_ns() - (0 if stamp == "now" else 350_000_000)
        p_m, q_m = fields(np.linalg.inv(t_world_mover(t0_ns, s)) @ t_goal)
        return p_m, q_m, "mover", s

    d0 = probe.next_diag()
    probe.stream_target(fn)
    cmds, err = settled_commands(probe, r_w, p_w, window_s=1.0, timeout=8.0)
    d = probe.next_diag()
    print(f"stamp {stamp}: FK of the commands vs the world pose {err} (m, rad)")
    assert d.state == "tracking", d.values
    assert d.f("rejected_frame") == d0.f("rejected_frame"), d.values
    assert d.f("tf_transforms_received") > 20, d.values
    stack.assert_sim_clean()


# ---------------------------------------------------------- robot_description
def _urdf_with_preset_joint_names():
    text = URDF_FIXTURE.read_text()
    for i in range(1, 8):
        text = text.replace(f'"lbr_A{i}"', f'"joint_a{i}"')
    assert all(f'"joint_a{i}"' in text for i in range(1, 8))
    return text


def _description_publisher(probe, topic):
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = probe.node.create_publisher(String, topic, qos)
    msg = String()
    msg.data = _urdf_with_preset_joint_names()
    return pub, msg


def _track_oracle_poses(probe, stack):
    """From a fresh srs_sim (at home) and node: go_to each oracle pose; FK
    of the settled commands must be on it. Returns (settled command, FK
    error) per pose."""
    probe.stream_q(probe.current_q())
    probe.wait_state("tracking", timeout=10)
    out = []
    # poses with one clearly best μ peak on one admissible interval: the
    # settled arm angle is then unique, whatever the timing on the way
    for name in ("A", "C"):
        q = poses.rad(poses.OPT_DEG[name])
        stack.go_to(q, settle_timeout=40.0)
        _wait_lambda_settled(probe)
        cmds, err = settled_commands(probe, *kin.fk(q))
        out.append((cmds[-1], err))
    return out


def _wait_lambda_settled(probe, timeout=20.0):
    """Until λ is on its goal in two diagnostics in a row."""
    deadline = time.monotonic() + timeout
    prev, d = None, None
    while time.monotonic() < deadline:
        d = probe.next_diag(3)
        lam, goal = d.f("lambda_deg"), d.f("lambda_goal_deg")
        settled = d.state == "tracking" and abs(lam - goal) < 1e-6
        if settled and prev is not None and abs(prev - lam) < 1e-6:
            return d
        prev = lam if settled else None
    raise AssertionError(f"λ did not settle within {timeout}s: {None if d is None else d.values}")


def _restart_sim(probe, stack, node):
    """Stop the node and srs_sim; srs_sim anew (at home); `node` becomes the
    stack's node (not started)."""
    probe.stop_stream()
    stack.stop()
    stack.node = node
    stack.start_sim()


@pytest.fixture(scope="module")
def preset_reference(probe, stack):
    """The oracle poses tracked by the node with the preset robot, from home."""
    _restart_sim(probe, stack, node_proc(log_name="test_tf-preset-reference"))
    stack.start_node()
    return _track_oracle_poses(probe, stack)


@pytest.mark.parametrize("when", ["before", "after"])
def test_robot_from_robot_description(probe, stack, preset_reference, when):
    topic = "/robot_description" if when == "before" else "/arm/urdf"
    args = ["-p", "robot:=robot_description"]
    if when == "after":
        args += ["-r", "robot_description:=/arm/urdf"]
    pub, msg = _description_publisher(probe, topic)
    try:
        _restart_sim(probe, stack, node_proc(*args, log_name=f"test_tf-description-{when}"))
        if when == "before":
            pub.publish(msg)
            time.sleep(0.5)
        t = time.monotonic()
        stack.node.start()
        if when == "after":
            time.sleep(3.0)
            assert stack.node.alive(), stack.node.log_tail()
            assert probe.commands.count_since(t) == 0, "the node commanded before it had a robot"
            assert "waiting for the robot's URDF on /arm/urdf" in stack.node.log_path.read_text()
            pub.publish(msg)
        wait_until(lambda: probe.commands.count_since(time.monotonic() - 0.5) > 100 or not stack.node.alive(),
                   30, what="commands from the robot_description node")
        assert stack.node.alive(), stack.node.log_tail()
        desc = _track_oracle_poses(probe, stack)
    finally:
        probe.node.destroy_publisher(pub)
    log = stack.node.log_path.read_text()
    assert "robot_description: robot iiwa14" in log, log[-2000:]
    for (q_p, e_p), (q_d, e_d) in zip(preset_reference, desc):
        dq = np.abs(q_p - q_d).max()
        print(f"{when}: preset {e_p}, robot_description {e_d} (m, rad); settled commands differ by {dq:.2e} rad "
              f"(preset {np.degrees(q_p).round(4).tolist()} deg, robot_description {np.degrees(q_d).round(4).tolist()} deg)")
        assert dq < 1e-6, f"the robot_description node settled {dq:.2e} rad away from the preset's commands"
    stack.assert_sim_clean()
