"""No chattering: with a static target the command stream settles — λ and
the joints stop moving and the switches counter stops growing — also for a
pose whose two μ peaks are nearly equal (where a selection without
hysteresis would flip between them), and while the target is re-published
with tiny (1e-7) numeric noise."""

import math
import time

import numpy as np
import pytest

import kin
import poses

WINDOW_S = 4.0
JOINT_STILL_RAD = 1e-6
LAMBDA_STILL_DEG = 1e-3


@pytest.fixture(scope="module")
def tracking(stack, probe):
    probe.stream_q(probe.current_q())
    probe.wait_state("tracking", timeout=5)
    return True


def _settle(stack, probe, q_goal, timeout=30.0):
    """On the pose, λ on its goal, and the commands constant for 1 s."""
    t_start = time.monotonic()
    stack.go_to(q_goal, settle_timeout=40.0)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        d = probe.next_diag(3)
        cmds = np.array([c for _, c in probe.commands.since(time.monotonic() - 1.0)])
        if (abs(d.f("lambda_deg") - d.f("lambda_goal_deg")) < 1e-3 and len(cmds) > 100
                and np.ptp(cmds, axis=0).max() < JOINT_STILL_RAD):
            return d
    raise AssertionError(f"never settled within {timeout}s of reaching the pose: "
                         f"(t, state, λ, λ goal, μ, μ best reachable, switches): {_history(probe, t_start, time.monotonic())}")


def _history(probe, t0, t1):
    return [(round(d.t - t0, 1), d.state, d.values.get("lambda_deg"), d.values.get("lambda_goal_deg"),
             d.values.get("mu"), d.values.get("mu_best_reachable"), d.values.get("switches"))
            for _, d in probe.diags["armangle_node"].since(t0 - 2, t1 + 1)]


def _assert_still(probe, stack, t0, t1, sw0):
    time.sleep(1.1)
    hist = _history(probe, t0, t1)
    d = probe.next_diag()
    assert d.f("switches") == sw0, (f"switches grew from {sw0} to {d.f('switches')} with a static target; "
                                    f"(t, state, λ, λ goal, μ, μ best reachable, switches): {hist}")
    cmds = np.array([c for _, c in probe.commands.since(t0, t1)])
    assert len(cmds) > 0.5 * 1000 * (t1 - t0), f"{len(cmds)} commands in {t1-t0:.1f}s"
    ptp = np.ptp(cmds, axis=0)
    assert ptp.max() < JOINT_STILL_RAD, (f"commands still move with a static target: ptp per joint {np.degrees(ptp)} deg; "
                                         f"(t, state, λ, λ goal, μ, μ best reachable, switches): {hist}")
    lam = np.array([v for _, v in probe.arm_angle.since(t0, t1)])
    assert len(lam) > 10, f"only {len(lam)} samples on /armangle_node/arm_angle"
    n_nan = int(np.sum(~np.isfinite(lam)))
    assert n_nan == 0, f"{n_nan} of {len(lam)} samples on /armangle_node/arm_angle are not finite while tracking a static target"
    lam_ptp = math.degrees(np.ptp(np.unwrap(lam)))
    assert lam_ptp < LAMBDA_STILL_DEG, f"λ oscillates by {lam_ptp:.4f} deg with a static target"
    assert d.state == "tracking"
    # λ's direction changes: a settled stream has none.
    d_lam = np.diff(np.unwrap(lam))
    sign_changes = int(np.sum(np.abs(np.diff(np.sign(d_lam[np.abs(d_lam) > 1e-9])))) > 0)
    assert sign_changes == 0, f"λ reversed direction {sign_changes} times"


@pytest.mark.parametrize("which", ["tour1", "optD"])
def test_static_target_settles(probe, stack, tracking, which):
    q_goal = poses.rad(poses.TOUR_DEG[1] if which == "tour1" else poses.OPT_DEG["D"])
    d = _settle(stack, probe, q_goal)
    sw0 = d.f("switches")
    t0 = time.monotonic()
    time.sleep(WINDOW_S)
    _assert_still(probe, stack, t0, time.monotonic(), sw0)
    stack.assert_sim_clean()


def test_near_tie_of_two_peaks_does_not_chatter(probe, stack, tracking):
    q_goal = poses.rad(poses.TIE_DEG)
    sm = kin.trace_self_motion(q_goal, step=0.01)
    m = sm.mus
    peaks = sorted([m[i] for i in range(5, len(m) - 5) if m[i] == m[max(0, i - 15):i + 16].max()], reverse=True)
    assert len(peaks) >= 2 and peaks[1] / peaks[0] > 0.98, f"test precondition: not a near tie: {peaks[:3]}"
    d = _settle(stack, probe, q_goal)
    sw0 = d.f("switches")
    t0 = time.monotonic()
    time.sleep(WINDOW_S)
    _assert_still(probe, stack, t0, time.monotonic(), sw0)
    stack.assert_sim_clean()


def test_target_noise_does_not_chatter(probe, stack, tracking):
    """The same near-tie pose, re-published with 1e-7 noise on every value
    (as from a perception pipeline or float32 round trips)."""
    q_goal = poses.rad(poses.TIE_DEG)
    d = _settle(stack, probe, q_goal)
    sw0 = d.f("switches")
    p, qv = kin.pose_msg_fields(q_goal)
    rng = np.random.default_rng(3)

    def noisy(t):
        qn = qv + rng.normal(0, 1e-7, 4)
        return p + rng.normal(0, 1e-7, 3), qn / np.linalg.norm(qn), "world"

    probe.stream_target(noisy, period=0.002)
    try:
        time.sleep(1.0)
        t0 = time.monotonic()
        time.sleep(WINDOW_S)
        t1 = time.monotonic()
        cmds = np.array([c for _, c in probe.commands.since(t0, t1)])
        ptp = np.ptp(cmds, axis=0)
        # 1e-7 m / rad of target noise may move the joints by about as much,
        # never by a switch between peaks.
        assert ptp.max() < 1e-4, f"commands move by up to {math.degrees(ptp.max()):.4f} deg under 1e-7 target noise"
        lam = np.array([v for _, v in probe.arm_angle.since(t0, t1)])
        assert np.all(np.isfinite(lam)), f"{int(np.sum(~np.isfinite(lam)))} non-finite λ samples"
        assert math.degrees(np.ptp(np.unwrap(lam))) < 0.01
        d = probe.next_diag()
        assert d.f("switches") == sw0, f"switches grew from {sw0} to {d.f('switches')} under target noise"
    finally:
        probe.stream_q(q_goal)
    stack.assert_sim_clean()
