"""Optimality: at steady state, μ of /joint_states is within 1% of the best
μ reachable by self-motion from there, computed independently in numpy by
tracing the self-motion manifold (Jacobian null space + Newton
re-projection) until the joint limits less the 2° margin or a full loop.

The poses are chosen so that the admissible self-motion is one interval
with one clearly best peak: the 5% hysteresis can then not legitimately
hold a lower one. Both properties are re-checked here (preconditions)."""

import math
import time

import numpy as np
import pytest

import kin
import poses

MU_TOL = 0.01
# A second local maximum of μ must be below this fraction of the best one.
CLEAR_PEAK = 0.90


@pytest.fixture(scope="module")
def approached(stack, probe):
    q0 = probe.current_q()
    probe.stream_q(q0)
    probe.wait_state("tracking", timeout=5)
    return True


def _wait_lambda_settled(probe, timeout=20.0):
    """Wait until λ is on its goal and stays (two diagnostics in a row)."""
    deadline = time.monotonic() + timeout
    prev = None
    while time.monotonic() < deadline:
        d = probe.next_diag(3)
        lam, goal = d.f("lambda_deg"), d.f("lambda_goal_deg")
        settled = d.state == "tracking" and abs(lam - goal) < 0.05
        if settled and prev is not None and abs(prev - lam) < 0.05:
            return d
        prev = lam if settled else None
    raise AssertionError(f"λ did not settle within {timeout}s: {d.values}")


@pytest.mark.parametrize("name", list(poses.OPT_DEG))
def test_steady_state_mu_is_reachable_optimum(probe, stack, approached, name):
    q_seed = poses.rad(poses.OPT_DEG[name])
    # Preconditions on the pose (numpy only).
    loop, runs = kin.admissible_runs(q_seed, step=0.01)
    assert loop.full_loop and len(runs) == 1, f"test precondition: pose {name} has {len(runs)} admissible intervals"

    stack.go_to(q_seed, settle_timeout=40.0)
    d = _wait_lambda_settled(probe)
    time.sleep(0.3)
    q = probe.current_q()
    r_t, p_t = kin.fk(q_seed)
    e_p, e_r = kin.pose_error(q, r_t, p_t)
    assert e_p < 1e-3 and math.degrees(e_r) < 0.1, f"not on the target: {e_p*1e3:.2f} mm, {math.degrees(e_r):.3f} deg"

    sm = kin.trace_self_motion(q, step=0.004)
    peaks = sm.local_maxima()
    assert len(peaks) == 1 or peaks[1] < CLEAR_PEAK * peaks[0], \
        f"test precondition: pose {name} has no clearly best peak: {peaks[:3]}"
    mu_q = kin.mu(q)
    mu_best = sm.mu_max
    print(f"pose {name}: mu(q) = {mu_q:.5f}, reachable optimum {mu_best:.5f} "
          f"(ratio {mu_q/mu_best:.4f}), node: mu {d.f('mu'):.5f} best_reachable {d.f('mu_best_reachable'):.5f} "
          f"best_global {d.f('mu_best_global'):.5f}; trace ends {sm.ends}, {len(sm.qs)} samples")
    assert mu_q >= (1 - MU_TOL) * mu_best, (
        f"pose {name}: steady-state mu {mu_q:.5f} is {100*(1-mu_q/mu_best):.2f}% below the reachable optimum "
        f"{mu_best:.5f} (at q = {np.degrees(sm.q_best).round(1).tolist()} deg; now q = {np.degrees(q).round(1).tolist()})")
    # The node's own view agrees with the independent one.
    assert math.isclose(d.f("mu"), mu_q, rel_tol=MU_TOL), (d.f("mu"), mu_q)
    assert math.isclose(d.f("mu_best_reachable"), mu_best, rel_tol=MU_TOL), (d.f("mu_best_reachable"), mu_best)
    # One interval: the global best is the reachable best.
    assert math.isclose(d.f("mu_best_global"), mu_best, rel_tol=MU_TOL), (d.f("mu_best_global"), mu_best)
    stack.assert_sim_clean()


def test_manipulability_topic_matches_joint_states(probe, stack, approached):
    t0 = time.monotonic()
    time.sleep(0.5)
    vals = [v for _, v in probe.manipulability.since(t0)]
    assert len(vals) >= 10, f"only {len(vals)} messages on /armangle_node/manipulability in 0.5 s"
    mu_q = kin.mu(probe.current_q())
    assert math.isclose(vals[-1], mu_q, rel_tol=MU_TOL), (vals[-1], mu_q)


def test_null_space_profile_consistent(probe, stack, approached):
    t0 = time.monotonic()
    time.sleep(0.5)
    profs = probe.profile.since(t0)
    assert len(profs) >= 3, f"only {len(profs)} profiles in 0.5 s (10 Hz expected)"
    prof = profs[-1][1]
    finite = prof[np.isfinite(prof)]
    assert len(prof) >= 36 and len(finite) > 0, f"profile of {len(prof)} samples, {len(finite)} finite"
    d = probe.next_diag()
    # Its maximum is the global best the node reports (up to the grid, and
    # the 6 digits of the diagnostics).
    assert finite.max() <= d.f("mu_best_global") * (1 + 1e-4)
    assert finite.max() >= d.f("mu_best_global") * 0.98
