"""Smooth, jerk-limited pose trajectories for the tests, made with the
`ruckig` Python package (independently of the node's own ruckig filter).

A trajectory moves the flange from pose A to pose B: the position on a
straight line and the orientation about the fixed axis of R_Aᵀ R_B, as one
4-DOF ruckig problem [x, y, z, θ] with phase synchronization, so all four
start and stop together and the position path is the straight line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

import kin

# Defaults: brisk but well inside what the arm can follow.
V_LIN, A_LIN, J_LIN = 0.15, 0.6, 3.0  # m/s, m/s², m/s³
V_ANG, A_ANG, J_ANG = 0.5, 2.0, 10.0  # rad/s, rad/s², rad/s³


@dataclass
class PoseTrajectory:
    r_a: np.ndarray
    p_a: np.ndarray
    axis: np.ndarray
    angle: float
    p_b: np.ndarray
    r_b: np.ndarray
    traj: Trajectory

    @classmethod
    def between(cls, r_a, p_a, r_b, p_b, v_lin=V_LIN, a_lin=A_LIN, j_lin=J_LIN,
                v_ang=V_ANG, a_ang=A_ANG, j_ang=J_ANG) -> "PoseTrajectory":
        rv = kin.rotvec_from_matrix(r_a.T @ r_b)
        angle = float(np.linalg.norm(rv))
        axis = rv / angle if angle > 1e-12 else np.array([0.0, 0.0, 1.0])
        inp = InputParameter(4)
        inp.current_position = [*map(float, p_a), 0.0]
        inp.current_velocity = [0.0] * 4
        inp.current_acceleration = [0.0] * 4
        inp.target_position = [*map(float, p_b), angle]
        inp.target_velocity = [0.0] * 4
        inp.target_acceleration = [0.0] * 4
        inp.max_velocity = [v_lin] * 3 + [v_ang]
        inp.max_acceleration = [a_lin] * 3 + [a_ang]
        inp.max_jerk = [j_lin] * 3 + [j_ang]
        inp.synchronization = Synchronization.Phase
        traj = Trajectory(4)
        res = Ruckig(4).calculate(inp, traj)
        assert res in (Result.Working, Result.Finished), f"ruckig failed: {res}"
        return cls(np.array(r_a), np.array(p_a), axis, angle, np.array(p_b), np.array(r_b), traj)

    @classmethod
    def between_configs(cls, q_a, q_b, **kw) -> "PoseTrajectory":
        r_a, p_a = kin.fk(q_a)
        r_b, p_b = kin.fk(q_b)
        return cls.between(r_a, p_a, r_b, p_b, **kw)

    @property
    def duration(self) -> float:
        return float(self.traj.duration)

    def pose_at(self, t: float):
        """(R, p) at t [s] from the start (clamped to [0, duration])."""
        t = min(max(t, 0.0), self.duration)
        pos, _, _ = self.traj.at_time(t)
        r = self.r_a @ kin.matrix_from_rotvec(self.axis * pos[3])
        return r, np.array(pos[:3])

    def speed_at(self, t: float):
        """(linear speed [m/s], angular speed [rad/s]) at t."""
        t = min(max(t, 0.0), self.duration)
        _, vel, _ = self.traj.at_time(t)
        return float(np.linalg.norm(vel[:3])), abs(float(vel[3]))

    def target_fn(self, t0: float, frame="world"):
        """For Probe.stream_target: the pose at wall time t (t0 = start)."""
        def fn(t):
            r, p = self.pose_at(t - t0)
            return p, kin.quat_from_matrix(r), frame
        return fn


def chain_fn(segments, t0, frame="world"):
    """Several trajectories one after another, for Probe.stream_target.
    Returns (fn, total duration, [(start offset, trajectory)])."""
    starts = []
    t = 0.0
    for s in segments:
        starts.append((t, s))
        t += s.duration
    total = t

    def pose(tr):
        for off, s in reversed(starts):
            if tr >= off:
                return s.pose_at(tr - off)
        return starts[0][1].pose_at(0.0)

    def fn(tw):
        r, p = pose(tw - t0)
        return p, kin.quat_from_matrix(r), frame

    return fn, total, pose


def angle_between(r_a, r_b) -> float:
    return kin.rotation_angle(r_a, r_b)


__all__ = ["PoseTrajectory", "chain_fn", "angle_between", "math"]
