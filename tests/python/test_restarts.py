"""Restarts: srs_sim restarted under a running node, and the node
restarted (gracefully and by SIGKILL) under a running simulator, with the
target still streaming. No jump in the commands: the first command after a
restart equals the current joint state, the following ones respect the
velocity limits, srs_sim counts no violation, and tracking resumes."""

import math
import time

import numpy as np
import pytest

import kin
import poses
from trajectories import PoseTrajectory

FIRST_CMD_TOL_RAD = math.radians(0.5)


@pytest.fixture(scope="module")
def tracking(stack, probe):
    probe.stream_q(probe.current_q())
    probe.wait_state("tracking", timeout=5)
    return True


def _assert_smooth(cmds, what, cycles):
    """Consecutive commands within the velocity limits over the node cycles
    between them (`cycles`: the node's cycle number of each command; a
    command lost on the way, or a cycle the node skipped, is no jump). Where
    the cycle number goes back (a new node instance) the pair is not judged
    here: the first command of a new instance is checked separately."""
    if len(cmds) < 2:
        return
    cycles = np.asarray(cycles)
    assert np.all(cycles >= 0), "commands without a cycle=<n> layout label"
    steps = np.abs(np.diff(cmds, axis=0))
    dk = np.diff(cycles)[:, None].astype(float)
    tol = kin.VEL_LIMIT * 0.001 * np.maximum(dk, 1.0) * (1 + 1e-6) + 1e-9
    worst = np.max(steps / tol, axis=1)
    worst[dk[:, 0] <= 0] = 0.0
    k = int(np.argmax(worst))
    assert worst[k] <= 1.0, (f"{what}: command jump of {np.degrees(steps[k]).round(3).tolist()} deg "
                             f"between consecutive commands #{k} and #{k+1} (cycles {cycles[k]}, {cycles[k+1]})")


def _smooth_since(probe, t0, what):
    seen = probe.commands.since(t0)
    cyc = [c for _, c in probe.command_cycles.since(t0)]
    n = min(len(seen), len(cyc))
    _assert_smooth(np.array([c for _, c in seen[:n]]), what, cyc[:n])


def _first_command_after(probe, t):
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        cmds = probe.commands.since(t)
        if cmds:
            return cmds[0]
        time.sleep(0.01)
    raise AssertionError("no command after the restart")


def _first_command_after_gap(probe, t0, gap_cycles):
    """(receive time, command) of the first command received after t0 whose
    cycle number is at least gap_cycles past the previous command's."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        cmds = probe.commands.since(t0)
        cyc = [c for _, c in probe.command_cycles.since(t0)]
        for k in range(1, min(len(cmds), len(cyc))):
            if cyc[k] - cyc[k - 1] >= gap_cycles:
                return cmds[k]
        time.sleep(0.01)
    raise AssertionError(f"no command after a gap of {gap_cycles} cycles")


def test_restart_sim_under_running_node(probe, stack, tracking):
    q_away = poses.rad(poses.TOUR_DEG[2])
    stack.go_to(q_away)
    t_stop = time.monotonic()
    stack.sim.stop()
    probe.wait_state("holding: joint states missing or stale", timeout=3, after=t_stop)
    time.sleep(0.5)
    probe.wait_quiet(probe.joint_states)
    t_start = time.monotonic()
    stack.start_sim()
    # The node sends nothing while joint states are stale, so its first
    # command after the restart is the one computed from the new simulator
    # instance's joint states: it must start where that instance stands (its
    # home; it does not move before it is commanded), not where the old one
    # was. That command is found by its cycle number: the first after a gap
    # of >= 300 cycles without commands. (Receive times are not used: this
    # probe may still be processing the old instance's last messages after
    # the restart, and it may miss the new instance's first joint states
    # while DDS discovery matches it.)
    new_js = probe.js_stamped.since(t_start)
    assert new_js, "no joint state stamped after the restart"
    t_js = new_js[0][0]
    t_cmd, cmd = _first_command_after_gap(probe, t_stop, gap_cycles=300)
    err = np.abs(cmd - kin.HOME).max()
    assert err < FIRST_CMD_TOL_RAD, (f"first command after the srs_sim restart is {math.degrees(err):.2f} deg from the "
                                     f"new instance's home: {np.degrees(cmd).round(2).tolist()} vs "
                                     f"{np.degrees(kin.HOME).round(2).tolist()}")
    probe.wait_state("tracking", timeout=5, after=t_js)
    stack.wait_settled_on(*kin.fk(q_away), timeout=20, require_still=False)
    _smooth_since(probe, t_cmd, "after the srs_sim restart")
    stack.assert_sim_clean()


@pytest.mark.parametrize("how", ["sigint", "sigkill"])
def test_restart_node_mid_motion(probe, stack, tracking, how):
    q_a = probe.current_q()
    q_b = poses.rad(poses.TOUR_DEG[3])
    traj = PoseTrajectory.between_configs(q_a, q_b)
    t0 = time.monotonic()
    probe.stream_target(traj.target_fn(t0))
    time.sleep(0.4 * traj.duration)
    if how == "sigkill":
        stack.node.kill()
    else:
        assert stack.node.stop() == 0, "armangle_node did not exit 0 on SIGINT"
    probe.wait_quiet(probe.commands, 0.3)
    t_down = time.monotonic()
    time.sleep(0.3)
    # The simulator holds its last command (once it has reached it).
    q_held = probe.current_q()
    still = np.array([q for _, q in probe.joint_states.since(t_down + 0.2)])
    assert len(still) and np.ptp(still, axis=0).max() < 1e-9, "srs_sim still moving 0.5 s after the node stopped"
    t_start = time.monotonic()
    stack.start_node()
    t_cmd, cmd = _first_command_after(probe, t_start)
    err = np.abs(cmd - q_held).max()
    assert err < FIRST_CMD_TOL_RAD, (f"first command after the node restart ({how}) is {math.degrees(err):.2f} deg "
                                     f"from the joint state")
    time.sleep(max(0.0, t0 + traj.duration - time.monotonic()))
    stack.wait_settled_on(*kin.fk(q_b), timeout=20, require_still=False)
    _smooth_since(probe, t_start, f"after the node restart ({how})")
    stack.assert_sim_clean()


def test_restart_both_in_reverse_order(probe, stack, tracking):
    """Node first, then the simulator: the node waits, then tracks."""
    q_goal = poses.rad(poses.TOUR_DEG[0])
    probe.stream_q(q_goal)
    stack.node.stop()
    stack.sim.stop()
    probe.wait_quiet(probe.commands)
    probe.wait_quiet(probe.joint_states)
    t0 = time.monotonic()
    stack.start_node(wait=False)
    probe.wait_state("waiting for joint states", timeout=15, after=t0)
    assert probe.commands.count_since(t0) == 0, "commands before any joint state"
    stack.start_sim()
    # The node's very first command: srs_sim does not move before it is
    # commanded, so that command must be where srs_sim stands, at home.
    t_cmd, cmd = _first_command_after(probe, t0)
    err = np.abs(cmd - kin.HOME).max()
    assert err < FIRST_CMD_TOL_RAD, f"the node's first command is {math.degrees(err):.2f} deg from the joint state"
    stack.wait_settled_on(*kin.fk(q_goal), timeout=20, require_still=False)
    stack.assert_sim_clean()
