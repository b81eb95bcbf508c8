"""Tracking: smooth ruckig pose trajectories are followed. FK (numpy) of
the node's commands and of /joint_states is compared with the target's
geometric path (the nearest point of the path, so a lag in time does not
count): every command within 0.5 mm and 0.005 rad during motion (the
node's guarantee); the simulated arm's joint states only within a gross
bound (srs_sim applies the commands at its own tick and limits its own
acceleration, so commands that arrive bunched move it off the path: a
limitation the README states), and only where the platform ran the node
and srs_sim in real time during the motion (the node lost at most 5 % of
its slots to the platform, no joint-state stamp gap exceeded 20 ms, and
srs_sim's diagnostics show no command gap over 20 ms nor more than 20
commands in one tick);
< 1 mm / 0.1° once the target stops."""

import math
import time

import numpy as np

import kin
from rosprobe import NODE_STATUS, SIM_STATUS
import poses
from trajectories import PoseTrajectory, chain_fn

# During motion every command's flange stays this close to the target's
# path...
PATH_POS_TOL_M = 0.5e-3
PATH_ROT_TOL_RAD = 0.005
# ... and the simulated arm's (its joint states) this close: a gross
# bound, see the module doc (measured 0.6-0.8 mm, 2-5 mm under real-time
# hogs).
ARM_POS_TOL_M = 30e-3
ARM_ROT_TOL_RAD = 0.1
# The platform ran the motion in real time: the node lost at most this
# share of its slots to it, srs_sim's joint-state stamps have no gap longer
# than this, and srs_sim received the commands without a gap longer than
# this or more than this many in one tick.
REALTIME_SLOTS_LOST_MAX = 0.05
REALTIME_JS_GAP_MAX_S = 0.020
REALTIME_COMMAND_GAP_MAX_MS = 20.0
REALTIME_COMMAND_BURST_MAX = 20
# ... and is at most this far behind it in time (median over the motion; a
# loose bound: the timing is the benchmarks' business).
LAG_TOL_S = 0.40
FINAL_POS_TOL_M = 1e-3
FINAL_ROT_TOL_DEG = 0.1


def _track(probe, stack, segments, settle_s=3.0):
    """Stream the segments back to back; return the joint-state samples
    during the motion and the pose function."""
    t0 = time.monotonic() + 0.05
    fn, total, pose = chain_fn(segments, t0)
    probe.stream_target(fn)
    time.sleep(total + 0.05)
    # Joint states by their own stamps: the probe's processing delay must
    # not count as the robot's lag.
    motion = probe.js_stamped.since(t0, t0 + total)
    r_end, p_end = pose(total)
    # The pose must be reached; λ may still travel in the null space.
    q_final = stack.wait_settled_on(r_end, p_end, timeout=settle_s + 10.0, require_still=False)
    return motion, pose, t0, total, q_final


def _realtime(probe, motion, t0, total):
    """Whether the platform ran the node and srs_sim in real time during
    the motion, and a description of how it did."""
    diags = [d for _, d in probe.diags[NODE_STATUS].since(t0 - 1.5, t0 + total + 1.5)]
    if len(diags) < 2:
        return False, "no node diagnostics around the motion"
    d0, d1 = diags[0], diags[-1]
    lost = d1.f("slots_lost_platform") - d0.f("slots_lost_platform")
    slots = d1.f("cycle") - d0.f("cycle") + lost + d1.f("slots_lost_own") - d0.f("slots_lost_own")
    stamps = np.array([t for t, _ in motion])
    gap = float(np.diff(stamps).max()) if len(stamps) > 1 else math.inf
    share = lost / max(slots, 1.0)
    # srs_sim's diagnostics each cover the second before them
    sims = [d for _, d in probe.diags[SIM_STATUS].since(t0 + 0.2, t0 + total + 1.5)]
    if not sims:
        return False, "no srs_sim diagnostics after the motion"
    cmd_gap = max(d.f("command_gap_ms_max") for d in sims)
    burst = max(d.f("command_burst_max") for d in sims)
    ok = (share <= REALTIME_SLOTS_LOST_MAX and gap <= REALTIME_JS_GAP_MAX_S
          and cmd_gap <= REALTIME_COMMAND_GAP_MAX_MS and burst <= REALTIME_COMMAND_BURST_MAX)
    return ok, (f"node slots lost to the platform {100*share:.2f} %, largest joint-state stamp gap {gap*1e3:.1f} ms, "
                f"commands at srs_sim: largest gap {cmd_gap:.1f} ms, up to {burst:.0f} in one tick")


def _assert_arm_on_path(probe, motion, t0, total, ep, er, lag):
    """The gross bound on the simulated arm, where the platform ran in
    real time (see the module doc)."""
    realtime, how = _realtime(probe, motion, t0, total)
    print(f"platform during the motion: {how}; the arm is {'judged' if realtime else 'NOT judged'}")
    if realtime:
        assert ep.max() < ARM_POS_TOL_M, f"arm off the path by {ep.max()*1e3:.3f} mm (lag ~{lag*1e3:.0f} ms; {how})"
        assert er.max() < ARM_ROT_TOL_RAD, f"arm's orientation off the path by {er.max():.5f} rad ({how})"


def _counters(probe):
    """The node's counters that explain a command off the path."""
    d = probe.last_diag()
    keys = ("following_errors", "resyncs", "safety_net_cycles", "accel_relaxed_cycles", "slots_lost_platform",
            "tracking")
    return "no diagnostics" if d is None else {k: d.values.get(k) for k in keys}


def _commands(probe, t0, total):
    """The commands received during the motion, as (t, q) samples."""
    return probe.commands.since(t0, t0 + total)


def _off_path(motion, pose, total, n=4000):
    """Per joint-state sample: the distance [m] from the flange to the
    nearest point of the path (a polyline through n + 1 poses), and the
    orientation error [rad] there."""
    ts = np.linspace(0.0, total, n + 1)
    path = [pose(t) for t in ts]
    pts = np.array([p for _, p in path])
    # unit quaternions of the path's orientations, for angles to many at once
    quats = np.array([kin.quat_from_matrix(r) for r, _ in path])
    seg = pts[1:] - pts[:-1]
    seg_len2 = np.maximum((seg * seg).sum(axis=1), 1e-30)
    ep, er = [], []
    for _, q in motion[::5]:
        r, p = kin.fk(q)
        u = np.clip(((p - pts[:-1]) * seg).sum(axis=1) / seg_len2, 0.0, 1.0)
        d = np.linalg.norm(pts[:-1] + seg * u[:, None] - p, axis=1)
        # the nearest point by position and orientation together (0.2 m per
        # rad, the path length's own measure): a pure rotation has many
        # points at one position. Orientation: the nearer end of each
        # segment (segments are a fraction of a millimetre and a milliradian).
        near = np.nonzero(d <= d.min() + 2e-3)[0]
        ends = quats[np.where(u[near] < 0.5, near, near + 1)]
        qa = kin.quat_from_matrix(r)
        sign = np.where(ends @ qa < 0.0, -1.0, 1.0)[:, None]
        # the rotation angle from the chord of the two unit quaternions
        # (precise near zero, unlike acos of their dot product)
        a = 4.0 * np.arctan2(np.linalg.norm(qa - sign * ends, axis=1),
                             np.linalg.norm(qa + sign * ends, axis=1))
        c = d[near] + 0.2 * a
        i = int(np.argmin(c))
        ep.append(d[near][i])
        er.append(a[i])
    return np.array(ep), np.array(er)


def _lag(motion, pose, t0, total):
    """Median time shift that best explains the position error."""
    shifts = np.arange(0.0, 0.301, 0.005)
    best = []
    for t, q in motion[::25]:
        tr = t - t0
        if tr < 0.2 or tr > total - 0.2:
            continue
        _, p = kin.fk(q)
        errs = [np.linalg.norm(p - pose(tr - s)[1]) for s in shifts]
        best.append(shifts[int(np.argmin(errs))])
    return float(np.median(best)) if best else 0.0


def test_tracks_a_tour_of_ruckig_trajectories(probe, stack):
    q0 = probe.current_q()
    probe.stream_q(q0)
    probe.wait_state("tracking", timeout=5)
    qs = [q0] + [poses.rad(q) for q in poses.TOUR_DEG] + [poses.rad(poses.HOME_DEG)]
    segments = [PoseTrajectory.between_configs(a, b) for a, b in zip(qs[:-1], qs[1:])]
    total = sum(s.duration for s in segments)
    assert 5 < total < 60, total
    motion, pose, t0, total, q_final = _track(probe, stack, segments)
    # (the rate itself is test_rate's business; this only guards the data)
    assert len(motion) > 0.5 * 1000 * total, f"only {len(motion)} joint states in {total:.1f}s"
    cp, cr = _off_path(_commands(probe, t0, total), pose, total)
    ep, er = _off_path(motion, pose, total)
    lag = _lag(motion, pose, t0, total)
    print(f"(probe delay up to {probe.probe_delay(t0)*1e3:.0f} ms) tour {total:.1f}s: commands off the path up to {cp.max()*1e3:.4f} mm, {cr.max():.5f} rad; joint states {ep.max()*1e3:.3f} mm, {er.max():.5f} rad; lag {lag*1e3:.0f} ms")
    assert cp.max() < PATH_POS_TOL_M, f"commands off the path by {cp.max()*1e3:.3f} mm; {_counters(probe)}"
    assert cr.max() < PATH_ROT_TOL_RAD, f"commands' orientation off the path by {cr.max():.5f} rad; {_counters(probe)}"
    _assert_arm_on_path(probe, motion, t0, total, ep, er, lag)
    assert lag <= LAG_TOL_S, f"lag {lag*1e3:.0f} ms"
    e_p, e_r = kin.pose_error(q_final, *kin.fk(qs[-1]))
    assert e_p < FINAL_POS_TOL_M and math.degrees(e_r) < FINAL_ROT_TOL_DEG, (e_p, math.degrees(e_r))
    d = probe.next_diag()
    assert d.state == "tracking", d.values
    stack.assert_sim_clean()


def test_tracks_a_pure_rotation_and_a_pure_translation(probe, stack):
    q0 = probe.current_q()
    r0, p0 = kin.fk(q0)
    r1 = r0 @ kin.rot_x(math.radians(25)) @ kin.rot_y(math.radians(-20))
    p2 = p0 + np.array([-0.10, 0.15, 0.08])
    segments = [PoseTrajectory.between(r0, p0, r1, p0), PoseTrajectory.between(r1, p0, r1, p2),
                PoseTrajectory.between(r1, p2, r0, p0)]
    motion, pose, t0, total, q_final = _track(probe, stack, segments)
    cp, cr = _off_path(_commands(probe, t0, total), pose, total)
    ep, er = _off_path(motion, pose, total)
    lag = _lag(motion, pose, t0, total)
    print(f"rotation/translation {total:.1f}s: commands off the path up to {cp.max()*1e3:.4f} mm, {cr.max():.5f} rad; joint states {ep.max()*1e3:.3f} mm, {er.max():.5f} rad; lag {lag*1e3:.0f} ms")
    assert cp.max() < PATH_POS_TOL_M, f"commands off the path by {cp.max()*1e3:.3f} mm"
    assert cr.max() < PATH_ROT_TOL_RAD, f"commands' orientation off the path by {cr.max():.5f} rad"
    _assert_arm_on_path(probe, motion, t0, total, ep, er, lag)
    e_p, e_r = kin.pose_error(q_final, r0, p0)
    assert e_p < FINAL_POS_TOL_M and math.degrees(e_r) < FINAL_ROT_TOL_DEG, (e_p, math.degrees(e_r))
    stack.assert_sim_clean()


def test_static_target_reached_exactly(probe, stack):
    q_goal = poses.rad(poses.TOUR_DEG[1])
    q = stack.go_to(q_goal)  # (waits for λ to settle too)
    e_p, e_r = kin.pose_error(q, *kin.fk(q_goal))
    assert e_p < FINAL_POS_TOL_M and math.degrees(e_r) < FINAL_ROT_TOL_DEG
    # The commands agree with the joint states once settled (srs_sim without
    # latency or noise follows the command).
    cmd = probe.commands.last()[1]
    e_p, e_r = kin.pose_error(cmd, *kin.fk(q_goal))
    assert e_p < FINAL_POS_TOL_M and math.degrees(e_r) < FINAL_ROT_TOL_DEG
