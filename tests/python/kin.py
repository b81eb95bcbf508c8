"""Independent numpy kinematics of the KUKA iiwa 14 R820 (S-R-S), for the
black-box tests.

Written from the robot description in the interface contract only (chained
elementary rotations, KUKA convention), deliberately NOT from the Rust code:
the tests compare the node against this model, so the two must not share
mistakes. Everything here is numeric (FK by chained transforms, geometric
Jacobian from the joint axes, μ = sqrt(det(J Jᵀ)), self-motion traced by
integrating the Jacobian null space with Newton re-projection).

Frames: everything is in the robot base frame `world`; the TCP is the flange
(the preset has no tool). Units: metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

D_BS = 0.360
D_SE = 0.420
D_EW = 0.400
D_WF = 0.126
POS_LIMIT_DEG = np.array([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0])
VEL_LIMIT_DEG_S = np.array([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0])
POS_LIMIT = np.radians(POS_LIMIT_DEG)
VEL_LIMIT = np.radians(VEL_LIMIT_DEG_S)
LIMIT_MARGIN = math.radians(2.0)
JOINT_NAMES = [f"joint_a{i}" for i in range(1, 8)]
HOME_DEG = np.array([0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0])
HOME = np.radians(HOME_DEG)

EZ = np.array([0.0, 0.0, 1.0])
EY = np.array([0.0, 1.0, 0.0])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@dataclass
class Chain:
    """Joint axes (unit, base frame) and points on them, plus S, E, W, flange."""

    axes: np.ndarray  # 7x3
    points: np.ndarray  # 7x3
    s: np.ndarray
    e: np.ndarray
    w: np.ndarray
    p: np.ndarray  # flange position
    r: np.ndarray  # flange rotation


def chain(q) -> Chain:
    q = np.asarray(q, dtype=float)
    r1 = rot_z(q[0])
    r2 = r1 @ rot_y(q[1])
    r3 = r2 @ rot_z(q[2])
    r4 = r3 @ rot_y(-q[3])
    r5 = r4 @ rot_z(q[4])
    r6 = r5 @ rot_y(q[5])
    r7 = r6 @ rot_z(q[6])
    s = np.array([0.0, 0.0, D_BS])
    e = s + r2 @ np.array([0.0, 0.0, D_SE])
    w = e + r4 @ np.array([0.0, 0.0, D_EW])
    p = w + r7 @ np.array([0.0, 0.0, D_WF])
    axes = np.array([
        EZ,  # A1: z of the base
        r1 @ EY,  # A2: y after A1
        r2 @ EZ,  # A3: z after A2
        -(r3 @ EY),  # A4: -y after A3 (Ry(-q4) is a rotation by q4 about -y)
        r4 @ EZ,  # A5
        r5 @ EY,  # A6
        r6 @ EZ,  # A7
    ])
    points = np.array([np.zeros(3), s, s, e, e, w, w])
    return Chain(axes, points, s, e, w, p, r7)


def fk(q):
    """Flange pose (R 3x3, p 3) in the base frame."""
    c = chain(q)
    return c.r, c.p


def jacobian(q) -> np.ndarray:
    """Geometric Jacobian 6x7 at the flange, rows [v; ω], base frame."""
    c = chain(q)
    j = np.zeros((6, 7))
    for i in range(7):
        j[:3, i] = np.cross(c.axes[i], c.p - c.points[i])
        j[3:, i] = c.axes[i]
    return j


def mu(q) -> float:
    """Yoshikawa manipulability sqrt(det(J Jᵀ)) (independent of the
    reference point and frame of J, since those change J by a unimodular
    factor)."""
    j = jacobian(q)
    return math.sqrt(max(0.0, float(np.linalg.det(j @ j.T))))


# ---------------------------------------------------------------- rotations
def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w), w >= 0."""
    t = np.trace(r)
    if t > 0.0:
        s = math.sqrt(t + 1.0) * 2.0
        w = 0.25 * s
        x = (r[2, 1] - r[1, 2]) / s
        y = (r[0, 2] - r[2, 0]) / s
        z = (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        w = (r[2, 1] - r[1, 2]) / s
        x = 0.25 * s
        y = (r[0, 1] + r[1, 0]) / s
        z = (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        w = (r[0, 2] - r[2, 0]) / s
        x = (r[0, 1] + r[1, 0]) / s
        y = 0.25 * s
        z = (r[1, 2] + r[2, 1]) / s
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        w = (r[1, 0] - r[0, 1]) / s
        x = (r[0, 2] + r[2, 0]) / s
        y = (r[1, 2] + r[2, 1]) / s
        z = 0.25 * s
    qv = np.array([x, y, z, w])
    qv /= np.linalg.norm(qv)
    return qv if qv[3] >= 0 else -qv


def matrix_from_quat(qv) -> np.ndarray:
    x, y, z, w = np.asarray(qv, dtype=float) / np.linalg.norm(qv)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rotvec_from_matrix(r: np.ndarray) -> np.ndarray:
    """Axis * angle, robust near 0 and π."""
    qv = quat_from_matrix(r)
    v = qv[:3]
    n = np.linalg.norm(v)
    if n < 1e-12:
        return 2.0 * v
    angle = 2.0 * math.atan2(n, qv[3])
    return v / n * angle


def matrix_from_rotvec(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    a = np.linalg.norm(v)
    if a < 1e-15:
        return np.eye(3)
    k = v / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Angle [rad] of r_aᵀ r_b."""
    # via the quaternion: acos of the trace loses ~1e-8 near zero
    return float(np.linalg.norm(rotvec_from_matrix(r_a.T @ r_b)))


def pose_error(q, r_t, p_t):
    """(position error [m], orientation error [rad]) of FK(q) vs (r_t, p_t)."""
    r, p = fk(q)
    return float(np.linalg.norm(p - p_t)), rotation_angle(r, r_t)


def _twist_error(q, r_t, p_t) -> np.ndarray:
    r, p = fk(q)
    return np.concatenate([p_t - p, rotvec_from_matrix(r_t @ r.T)])


# ------------------------------------------------------------ numeric IK
def project_to_pose(q, r_t, p_t, tol=1e-11, max_iter=50):
    """Newton (min-norm) projection of q onto the pose (r_t, p_t).
    Returns (q, converged)."""
    q = np.array(q, dtype=float)
    for _ in range(max_iter):
        err = _twist_error(q, r_t, p_t)
        if float(err @ err) < tol * tol:
            return q, True
        j = jacobian(q)
        q = q + np.linalg.lstsq(j, err, rcond=None)[0]
    err = _twist_error(q, r_t, p_t)
    return q, bool(float(err @ err) < 1e-16)


def null_vector(q, prev=None) -> np.ndarray:
    _, _, vt = np.linalg.svd(jacobian(q))
    n = vt[-1]
    if prev is not None and float(n @ prev) < 0.0:
        n = -n
    return n


def within_limits(q, margin=LIMIT_MARGIN) -> bool:
    return bool(np.all(np.abs(q) <= POS_LIMIT - margin))


@dataclass
class SelfMotion:
    """μ along the self-motion manifold through a start configuration, within
    the joint limits less a margin (or a full loop)."""

    qs: np.ndarray  # N x 7, ordered from one end to the other
    mus: np.ndarray  # N
    full_loop: bool
    ends: list = field(default_factory=list)  # why each direction stopped

    @property
    def mu_max(self) -> float:
        return float(self.mus.max())

    @property
    def q_best(self) -> np.ndarray:
        return self.qs[int(self.mus.argmax())]

    def local_maxima(self, min_prominence_ratio=0.002):
        """Values of the interior local maxima of μ (and of the ends if μ
        rises toward them), biggest first. Tiny wiggles are ignored."""
        m = self.mus
        n = len(m)
        if n < 3:
            return sorted(m.tolist(), reverse=True)
        peaks = []
        if self.full_loop:
            idx = range(n)
            get = lambda i: m[i % n]  # noqa: E731
        else:
            idx = range(n)
            get = lambda i: m[min(max(i, 0), n - 1)]  # noqa: E731
        win = max(3, n // 200)
        for i in idx:
            v = m[i]
            neigh = [get(i + k) for k in range(-win, win + 1) if k != 0]
            if all(v >= x for x in neigh):
                peaks.append(float(v))
        # merge plateaus/duplicates
        peaks.sort(reverse=True)
        merged = []
        for p in peaks:
            if not merged or abs(merged[-1] - p) > min_prominence_ratio * merged[0]:
                merged.append(p)
        return merged


def wrap(a):
    """Angles wrapped to [-π, π)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def trace_self_motion(q0, step=0.004, margin=LIMIT_MARGIN, max_steps=20000) -> SelfMotion:
    """Trace the self-motion manifold of FK(q0) from q0 both ways by
    integrating the null space of J (step [rad] in joint space), re-projecting
    onto the pose with Newton after every step, until a joint limit less
    `margin` is crossed or the curve closes on itself (modulo 2π per joint).
    `margin=None` ignores the limits (the whole loop)."""
    q0 = np.asarray(q0, dtype=float)
    r_t, p_t = fk(q0)
    ends = []
    branches = []
    full_loop = False
    n0 = null_vector(q0)
    for direction in (+1.0, -1.0):
        qs = []
        q = q0.copy()
        n = direction * n0
        travelled = 0.0
        end = "max_steps"
        for _ in range(max_steps):
            n = null_vector(q, n)
            # midpoint (RK2) step along the null space
            q_mid = q + 0.5 * step * n
            n_mid = null_vector(q_mid, n)
            q_new = q + step * n_mid
            q_new, ok = project_to_pose(q_new, r_t, p_t)
            if not ok:
                end = "projection failed"
                break
            if margin is not None and not within_limits(q_new, margin):
                # bisect the crossing so the end sample sits on the boundary
                lo, hi = 0.0, 1.0
                for _ in range(30):
                    mid = 0.5 * (lo + hi)
                    qm, okm = project_to_pose(q + mid * (q_new - q), r_t, p_t)
                    if okm and within_limits(qm, margin):
                        lo = mid
                    else:
                        hi = mid
                qb, okb = project_to_pose(q + lo * (q_new - q), r_t, p_t)
                if okb and within_limits(qb, margin * 0.999):
                    qs.append(qb)
                end = "limit"
                break
            travelled += float(np.linalg.norm(q_new - q))
            q = q_new
            qs.append(q)
            if travelled > 20 * step and float(np.linalg.norm(wrap(q - q0))) < 1.5 * step:
                end = "loop"
                full_loop = True
                break
        ends.append(end)
        branches.append(qs)
        if full_loop:
            break
    if full_loop:
        all_q = [q0] + branches[0]
    else:
        all_q = list(reversed(branches[1])) + [q0] + branches[0]
    all_q = np.array(all_q)
    mus = np.array([mu(q) for q in all_q])
    return SelfMotion(all_q, mus, full_loop, ends)


def random_config(rng, margin_deg=10.0):
    lim = np.radians(POS_LIMIT_DEG - margin_deg)
    return rng.uniform(-lim, lim)


def pose_msg_fields(q):
    """(position xyz, quaternion xyzw) of FK(q)."""
    r, p = fk(q)
    return p, quat_from_matrix(r)


def admissible_runs(q0, margin=LIMIT_MARGIN, step=0.004):
    """The whole self-motion loop of FK(q0) (limits ignored), split into the
    runs that lie within the limits less `margin` (joint values wrapped to
    (-π, π], as a closed-form IK would produce them). Returns (loop, runs),
    runs as lists of index arrays into loop.qs."""
    loop = trace_self_motion(q0, step=step, margin=None)
    ok = np.array([within_limits(wrap(q), margin) for q in loop.qs])
    n = len(ok)
    if ok.all():
        return loop, [np.arange(n)]
    if not ok.any():
        return loop, []
    start = int(np.argmin(ok))  # an inadmissible sample: runs start after it
    runs, cur = [], []
    for k in range(1, n + 1):
        i = (start + k) % n
        if ok[i]:
            cur.append(i)
        elif cur:
            runs.append(np.array(cur))
            cur = []
    if cur:
        runs.append(np.array(cur))
    return loop, runs
