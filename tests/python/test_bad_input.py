"""Bad input, each followed by recovery. In every case: no non-finite and
no limit-violating command (checked on every command by the probe, and by
srs_sim's counters), the node's diagnostics say why, and valid input
brings it back to tracking.

Order matters only in that each test starts from, and ends in, tracking a
valid target near home."""

import contextlib
import math
import threading
import time

import numpy as np
import pytest

import kin
import poses

# Short timeouts (set by parameters below) keep the module fast; the
# behaviour under test does not depend on the values.
NODE_ARGS = ["-p", "target_timeout_s:=0.5", "-p", "joint_state_timeout_s:=0.1"]
NEARLY_UNIT_DEVIATION = 1e-5


@pytest.fixture(scope="module")
def base_q(stack, probe):
    """A valid target (FK of a configuration near home), tracked."""
    q = poses.rad(poses.TOUR_DEG[0])
    probe.stream_q(probe.current_q())
    probe.wait_state("tracking", timeout=5)
    stack.go_to(q)
    return q


@pytest.fixture
def base(stack, probe, base_q):
    """Each test starts tracking the valid target, whatever the previous
    test left behind (so that one failure does not cascade)."""
    if stack.sim.popen is not None and stack.sim.alive():
        stack.sim.resume()
    time.sleep(0.3)
    js_flowing = probe.joint_states.count_since(time.monotonic() - 0.3) > 30
    if not (stack.sim.alive() and stack.node.alive() and js_flowing):
        # (a previous test left a dead or silent process behind: start over)
        stack.stop()
        probe.stream_q(kin.HOME)
        stack.start()
    t = time.monotonic()
    probe.stream_q(base_q)
    probe.wait_state("tracking", timeout=10, after=t)
    stack.wait_settled_on(*kin.fk(base_q), timeout=40)
    return base_q


def _valid(probe, q):
    p, qv = kin.pose_msg_fields(q)
    return p, qv


def _commands_held(probe, t0, t1, tol=1e-9):
    cmds = np.array([c for _, c in probe.commands.since(t0, t1)])
    # (the rate is test_rate's business: here, that it keeps publishing)
    assert len(cmds) > 0.5 * 1000 * (t1 - t0), f"only {len(cmds)} commands while holding ({t1-t0:.1f}s)"
    ptp = np.ptp(cmds, axis=0).max()
    assert ptp <= tol, f"commands moved by {math.degrees(ptp):.4f} deg while holding"
    return cmds


def _recover(probe, stack, q):
    t = time.monotonic()
    probe.stream_q(q)
    probe.wait_state("tracking", timeout=5, after=t)
    q_now = stack.wait_settled_on(*kin.fk(q), timeout=20, require_still=False)
    return q_now


def _counter(probe, key, after):
    d = probe.wait_diag(lambda d: True, 3, after=after)
    return d.f(key), d


@contextlib.contextmanager
def _publishing_joint_states(probe, names, positions, period=0.004):
    """Publish a fixed joint state from a thread while the block runs."""
    stop = threading.Event()

    def run():
        while not stop.is_set():
            probe.publish_joint_state(names, positions)
            time.sleep(period)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join(2)
        # no later node may take its last sample for the arm's state
        probe.close_joint_state_publisher()


@contextlib.contextmanager
def _sim_away(stack, probe):
    """srs_sim gone for the block (stopped, so no joint states at all), then
    back where the arm was (home_deg = its last position)."""
    q_last = probe.current_q()
    stack.sim.stop()
    probe.wait_quiet(probe.joint_states, 0.3)
    try:
        yield q_last
    finally:
        home = ",".join(f"{v:.9f}" for v in np.degrees(q_last))
        argv = stack.sim.argv
        stack.sim.argv = [argv[0], "--ros-args", "-p", f"home_deg:=[{home}]"]
        try:
            stack.start_sim()
        finally:
            stack.sim.argv = argv


def _bad_stream(probe, q, mutate, period=0.01):
    p, qv = _valid(probe, q)
    p2, qv2, frame = mutate(np.array(p), np.array(qv))
    probe.stream_target(lambda t: (p2, qv2, frame), period)


@pytest.mark.parametrize("case,key", [
    ("nan_position", "rejected_nonfinite"),
    ("inf_position", "rejected_nonfinite"),
    ("nan_quaternion", "rejected_nonfinite"),
    ("non_unit_quaternion", "rejected_quaternion"),
    ("zero_quaternion", "rejected_quaternion"),
    ("wrong_frame", "rejected_frame"),
])
def test_rejected_target_then_recovery(probe, stack, base, case, key):
    mutations = {
        "nan_position": lambda p, qv: (np.array([math.nan, p[1], p[2]]), qv, "world"),
        "inf_position": lambda p, qv: (np.array([p[0], math.inf, p[2]]), qv, "world"),
        "nan_quaternion": lambda p, qv: (p, np.array([qv[0], math.nan, qv[2], qv[3]]), "world"),
        "non_unit_quaternion": lambda p, qv: (p, qv * 1.5, "world"),
        "zero_quaternion": lambda p, qv: (p, np.zeros(4), "world"),
        "wrong_frame": lambda p, qv: (p, qv, "base_link"),
    }
    t0 = time.monotonic()
    before, d0 = _counter(probe, key, t0)
    cmd_before = probe.commands.last()[1]
    _bad_stream(probe, base, mutations[case])
    # Only bad targets now: each is rejected and counted, and after the
    # timeout the node holds because its last valid target went stale.
    d = probe.wait_state("holding: stale target", timeout=3, after=d0.t + 1e-6)
    assert d.f(key) > before, f"{key} did not grow: {before} -> {d.f(key)}"
    assert d.values.get("hold_reason"), f"no hold_reason while holding: {d.values}"
    t1 = time.monotonic()
    time.sleep(0.5)
    held = _commands_held(probe, t1, time.monotonic())
    # It held where it was: no jump toward anything.
    assert np.abs(held[0] - cmd_before).max() < math.radians(0.5)
    stack.assert_sim_clean()
    _recover(probe, stack, base)


def test_old_stamp_rejected_then_recovery(probe, stack, base):
    """A target whose stamp is older than target_timeout_s (0.5 s here) by
    the node's clock is refused and counted; a 0.2 s old one is not."""
    t0 = time.monotonic()
    before, d0 = _counter(probe, "rejected_stale", t0)
    try:
        probe.stamp_age_s = 0.2
        probe.stream_q(base)
        time.sleep(1.5)
        d = probe.wait_diag(lambda d: True, 3, after=d0.t + 1.0)
        assert d.state == "tracking", d.values
        assert d.f("rejected_stale") == before, "a target stamped 0.2 s ago was refused"
        cmd_before = probe.commands.last()[1]
        probe.stamp_age_s = 2.0
        d = probe.wait_state("holding: stale target", timeout=3, after=d.t + 1e-6)
        assert d.f("rejected_stale") > before, f"rejected_stale did not grow: {before} -> {d.f('rejected_stale')}"
        t1 = time.monotonic()
        time.sleep(0.5)
        held = _commands_held(probe, t1, time.monotonic())
        assert np.abs(held[0] - cmd_before).max() < math.radians(0.5)
    finally:
        probe.stamp_age_s = 0.0
    stack.assert_sim_clean()
    _recover(probe, stack, base)


def test_nearly_unit_quaternion_accepted(probe, stack, base):
    t0 = time.monotonic()
    d0 = probe.wait_diag(lambda d: True, 3, after=t0)
    rej0, rec0 = d0.f("rejected_quaternion"), d0.f("targets_received")
    _bad_stream(probe, base, lambda p, qv: (p, qv * (1 + NEARLY_UNIT_DEVIATION), "world"))
    time.sleep(1.5)
    d = probe.wait_diag(lambda d: True, 3, after=d0.t + 1.0)
    assert d.state == "tracking", d.values
    assert d.f("rejected_quaternion") == rej0, "a quaternion of norm 1 + 1e-5 was rejected"
    assert d.f("targets_received") > rec0 + 50
    _recover(probe, stack, base)


def test_unreachable_target_holds_then_recovers(probe, stack, base):
    t0 = time.monotonic()
    cmd_before = probe.commands.last()[1]
    p, qv = _valid(probe, base)
    far = np.array([1.5, 0.8, 0.9])  # 1.9 m from the shoulder; the arm reaches < 1 m
    probe.stream_static(far, qv)
    d = probe.wait_state("holding: target unreachable", timeout=3, after=t0)
    assert d.values.get("hold_reason"), d.values
    t1 = time.monotonic()
    time.sleep(0.5)
    held = _commands_held(probe, t1, time.monotonic())
    assert np.abs(held[0] - cmd_before).max() < math.radians(0.5)
    stack.assert_sim_clean()
    _recover(probe, stack, base)


def test_empty_admissible_set_holds_then_recovers(probe, stack, base):
    # Wrist straight below the shoulder at 0.6 m: the upper arm would have to
    # point at least 138° away from vertical (elbow triangle 0.42/0.40/0.60),
    # beyond |q2| <= 120° - 2° for every arm angle and every branch, while
    # the shoulder-wrist distance itself is fine (q4 = 96°).
    r_sw = 0.6
    alpha = math.acos((kin.D_SE**2 + r_sw**2 - kin.D_EW**2) / (2 * kin.D_SE * r_sw))
    assert math.pi - alpha > kin.POS_LIMIT[1] - kin.LIMIT_MARGIN + math.radians(15)
    q4 = math.pi - math.acos((kin.D_SE**2 + kin.D_EW**2 - r_sw**2) / (2 * kin.D_SE * kin.D_EW))
    assert q4 < kin.POS_LIMIT[3] - kin.LIMIT_MARGIN
    r_down = kin.rot_y(math.pi)  # flange z pointing down, continuing the arm
    w = np.array([0.0, 0.0, kin.D_BS - r_sw])
    p = w + r_down @ np.array([0.0, 0.0, kin.D_WF])
    t0 = time.monotonic()
    cmd_before = probe.commands.last()[1]
    probe.stream_static(p, kin.quat_from_matrix(r_down))
    d = probe.wait_state("holding: no admissible arm angle", timeout=3, after=t0)
    assert d.values.get("hold_reason"), d.values
    t1 = time.monotonic()
    time.sleep(0.5)
    held = _commands_held(probe, t1, time.monotonic())
    assert np.abs(held[0] - cmd_before).max() < math.radians(0.5)
    stack.assert_sim_clean()
    _recover(probe, stack, base)


def test_stale_target_holds_then_recovers(probe, stack, base):
    probe.stop_stream()
    t0 = time.monotonic()
    d = probe.wait_state("holding: stale target", timeout=3, after=t0)
    assert d.values.get("hold_reason"), d.values
    t1 = time.monotonic()
    time.sleep(0.5)
    _commands_held(probe, t1, time.monotonic())
    stack.assert_sim_clean()
    _recover(probe, stack, base)


def test_joint_states_missing_holds_then_recovers(probe, stack, base):
    probe.stream_q(base)
    t0 = time.monotonic()
    stack.sim.pause()
    try:
        d = probe.wait_state("holding: joint states missing or stale", timeout=3, after=t0)
        assert d.values.get("hold_reason"), d.values
        t1 = time.monotonic()
        time.sleep(0.5)
        # No command while joint states are stale (README); the first 0.1 s
        # after the diagnostic may still hold commands in flight.
        cmds = [c for _, c in probe.commands.since(t1 + 0.1)]
        assert not cmds, f"{len(cmds)} commands sent without joint states"
    finally:
        stack.sim.resume()
    t2 = time.monotonic()
    probe.wait_state("tracking", timeout=5, after=t2)
    stack.wait_settled_on(*kin.fk(base), timeout=20, require_still=False)
    stack.assert_sim_clean()


def test_joint_states_gone_then_back_in_place(probe, stack, base):
    """srs_sim exits (no joint states at all) and comes back where the arm
    was: hold, then track again."""
    probe.stream_q(base)
    t0 = time.monotonic()
    with _sim_away(stack, probe):
        d = probe.wait_state("holding: joint states missing or stale", timeout=3, after=t0)
        assert d.values.get("hold_reason"), d.values
        time.sleep(0.5)
        t1 = time.monotonic()
    probe.wait_state("tracking", timeout=5, after=t1)
    stack.wait_settled_on(*kin.fk(base), timeout=20, require_still=False)
    stack.assert_sim_clean()


def test_joint_name_mismatch_rejected_then_recovers(probe, stack, base):
    probe.stream_q(base)
    q = probe.current_q()
    t0 = time.monotonic()
    d0 = probe.wait_diag(lambda d: True, 3, after=t0)
    rej0 = d0.f("rejected_joint_state")
    with _sim_away(stack, probe):
        wrong = [f"iiwa_joint_{i}" for i in range(1, 8)]
        with _publishing_joint_states(probe, wrong, q):
            time.sleep(1.0)
            d = probe.wait_diag(lambda d: True, 3)
        assert d.f("rejected_joint_state") > rej0, f"rejected_joint_state did not grow: {rej0} -> {d.f('rejected_joint_state')}"
        assert d.state == "holding: joint states missing or stale", d.values
    t2 = time.monotonic()
    probe.wait_state("tracking", timeout=5, after=t2)
    stack.wait_settled_on(*kin.fk(base), timeout=20, require_still=False)
    stack.assert_sim_clean()


def test_joint_states_matched_by_name_not_order(probe, stack, base):
    """Correct names in another order (and one extra joint) are accepted."""
    probe.stream_q(base)
    q = probe.current_q()
    t0 = time.monotonic()
    d0 = probe.wait_diag(lambda d: True, 3, after=t0)
    rej0 = d0.f("rejected_joint_state")
    order = [6, 2, 0, 4, 1, 5, 3]
    names = [kin.JOINT_NAMES[i] for i in order] + ["gripper_finger"]
    pos = [q[i] for i in order] + [0.01]
    with _sim_away(stack, probe):
        with _publishing_joint_states(probe, names, pos):
            time.sleep(1.0)
            d = probe.wait_diag(lambda d: True, 3)
            cmd = probe.commands.last()[1]
        assert d.state == "tracking", f"permuted joint states were not accepted: {d.values}"
        assert d.f("rejected_joint_state") == rej0
        assert np.abs(cmd - q).max() < math.radians(0.1), np.degrees(cmd - q)
    probe.wait_state("tracking", timeout=5)
    stack.wait_settled_on(*kin.fk(base), timeout=20, require_still=False)


def test_waiting_without_joint_states(probe, stack, base):
    """A node with no joint state at all waits and commands nothing."""
    from rosprobe import node_proc
    stack.node.stop()
    stack.sim.stop()
    probe.wait_quiet(probe.commands)
    t0 = time.monotonic()
    lonely = node_proc(log_name="bad_input-node-without-sim").start()
    try:
        d = probe.wait_state("waiting for joint states", timeout=15, after=t0)
        assert d.state == "waiting for joint states"
        time.sleep(1.0)
        assert probe.commands.count_since(t0) == 0, "commands published before any joint state"
    finally:
        lonely.stop()
    # Bring the module's stack back (at home, with home as the target).
    probe.stream_q(kin.HOME)
    stack.start()
    probe.wait_state("tracking", timeout=5)
