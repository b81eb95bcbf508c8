"""Self-checks of the independent numpy kinematics (no ROS, no binaries).

The black-box tests judge the node with this model, so it is checked here on
its own: FK against hand-derived configurations, the geometric Jacobian
against finite differences of FK, μ against its invariances, and the
self-motion tracer against the pose it must keep.
"""

import math

import numpy as np
import pytest

import kin


def test_fk_zero_is_stretched_up():
    r, p = kin.fk(np.zeros(7))
    np.testing.assert_allclose(p, [0, 0, kin.D_BS + kin.D_SE + kin.D_EW + kin.D_WF], atol=1e-12)
    np.testing.assert_allclose(r, np.eye(3), atol=1e-12)


def test_fk_hand_derived_configs():
    # A2 = +90°: the whole arm lies along +x (Ry(+90°) maps z to +x).
    q = np.radians([0, 90, 0, 0, 0, 0, 0])
    _, p = kin.fk(q)
    np.testing.assert_allclose(p, [kin.D_SE + kin.D_EW + kin.D_WF, 0, kin.D_BS], atol=1e-12)
    # A1 = 90° then A2 = 90°: along +y.
    q = np.radians([90, 90, 0, 0, 0, 0, 0])
    _, p = kin.fk(q)
    np.testing.assert_allclose(p, [0, kin.D_SE + kin.D_EW + kin.D_WF, kin.D_BS], atol=1e-12)
    # A4 = +90° bends the forearm about -y: from straight up it points to -x.
    q = np.radians([0, 0, 0, 90, 0, 0, 0])
    c = kin.chain(q)
    np.testing.assert_allclose(c.e, [0, 0, kin.D_BS + kin.D_SE], atol=1e-12)
    np.testing.assert_allclose(c.w, [-kin.D_EW, 0, kin.D_BS + kin.D_SE], atol=1e-12)
    np.testing.assert_allclose(c.p, [-kin.D_EW - kin.D_WF, 0, kin.D_BS + kin.D_SE], atol=1e-12)
    # A7 only rotates the flange about its own axis.
    r0, p0 = kin.fk(kin.HOME)
    q = kin.HOME.copy()
    q[6] = 0.7
    r1, p1 = kin.fk(q)
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    np.testing.assert_allclose(r0.T @ r1, kin.rot_z(0.7), atol=1e-12)


def test_home_flange():
    # home [0,30,0,-60,0,60,0] deg, against the contract's formulas written
    # out term by term.
    q = kin.HOME
    r = kin.rot_z(q[0]) @ kin.rot_y(q[1]) @ kin.rot_z(q[2]) @ kin.rot_y(-q[3]) @ kin.rot_z(q[4]) @ kin.rot_y(q[5]) @ kin.rot_z(q[6])
    s = np.array([0, 0, kin.D_BS])
    e = s + kin.rot_z(q[0]) @ kin.rot_y(q[1]) @ [0, 0, kin.D_SE]
    w = e + kin.rot_z(q[0]) @ kin.rot_y(q[1]) @ kin.rot_z(q[2]) @ kin.rot_y(-q[3]) @ [0, 0, kin.D_EW]
    p = w + r @ [0, 0, kin.D_WF]
    r_k, p_k = kin.fk(q)
    np.testing.assert_allclose(p_k, p, atol=1e-12)
    np.testing.assert_allclose(r_k, r, atol=1e-12)
    # Upper arm tilted forward by 30°, A4 = -60° about -y tilts the forearm
    # another 60° forward: forearm at 90° → horizontal; A6 = 60° pitches the
    # flange a further 60°: it points 150° from up.
    assert abs(p[2] - (kin.D_BS + kin.D_SE * math.cos(math.radians(30)) + kin.D_WF * math.cos(math.radians(150)))) < 1e-12


@pytest.mark.parametrize("seed", range(20))
def test_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    q = kin.random_config(rng)
    j = kin.jacobian(q)
    r0, p0 = kin.fk(q)
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        r1, p1 = kin.fk(q + dq)
        r2, p2 = kin.fk(q - dq)
        v = (p1 - p2) / (2 * h)
        w = kin.rotvec_from_matrix(r1 @ r2.T) / (2 * h)
        np.testing.assert_allclose(j[:3, i], v, atol=1e-7)
        np.testing.assert_allclose(j[3:, i], w, atol=1e-7)


@pytest.mark.parametrize("seed", range(10))
def test_mu_invariances(seed):
    rng = np.random.default_rng(100 + seed)
    q = kin.random_config(rng)
    m = kin.mu(q)
    # q1 and q7 do not change μ (base rotation, flange rotation).
    q2 = q.copy()
    q2[0] += 0.9
    q2[6] -= 1.3
    assert abs(kin.mu(q2) - m) < 1e-10 * max(1.0, m)
    # Same value from J at the wrist point instead of the flange.
    c = kin.chain(q)
    j = kin.jacobian(q)
    shift = np.eye(6)
    d = c.p - c.w
    shift[:3, 3:] = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
    jw = shift @ j
    mw = math.sqrt(max(0.0, np.linalg.det(jw @ jw.T)))
    assert abs(mw - m) < 1e-10


def test_mu_zero_when_stretched():
    assert kin.mu(np.zeros(7)) < 1e-9
    assert kin.mu(kin.HOME) > 1e-3


def test_quaternion_round_trip():
    rng = np.random.default_rng(7)
    for _ in range(50):
        r, _ = kin.fk(kin.random_config(rng))
        qv = kin.quat_from_matrix(r)
        assert abs(np.linalg.norm(qv) - 1) < 1e-12
        np.testing.assert_allclose(kin.matrix_from_quat(qv), r, atol=1e-12)
        np.testing.assert_allclose(kin.matrix_from_rotvec(kin.rotvec_from_matrix(r)), r, atol=1e-10)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_self_motion_keeps_pose_and_limits(seed):
    rng = np.random.default_rng(seed)
    q0 = kin.random_config(rng, margin_deg=30)
    r_t, p_t = kin.fk(q0)
    sm = kin.trace_self_motion(q0, step=0.01)
    assert len(sm.qs) > 10
    for q in sm.qs[:: max(1, len(sm.qs) // 50)]:
        e_p, e_r = kin.pose_error(q, r_t, p_t)
        assert e_p < 1e-9 and e_r < 1e-9
        assert kin.within_limits(q, kin.LIMIT_MARGIN * 0.999)
    # q4 (the elbow angle) is constant along the self-motion of an S-R-S arm.
    assert np.ptp(np.abs(sm.qs[:, 3])) < 1e-7
    assert sm.full_loop or sm.ends == ["limit", "limit"]
