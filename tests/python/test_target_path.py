"""The planned arm angle along an announced path: a nav_msgs/Path on
~/target_path, then /target_pose streamed along it. The node plans λ over
the path ahead (plan_source "path" on /diagnostics, its λ goal taken from
the plan), every command stays on the path, and the end is reached. A
path the node cannot use is refused and counted; an empty one withdraws
it. Without a path, a moving stream without a trap ahead is left to the
greedy rule (plan_source "none"): a plan over its extrapolation is handed
over only against a trap."""

import json
import math
import time
from pathlib import Path as FilePath

import numpy as np
from nav_msgs.msg import Path
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy

import kin
import poses
from rosprobe import NODE_STATUS, wait_until
from test_tracking import FINAL_POS_TOL_M, FINAL_ROT_TOL_DEG, PATH_POS_TOL_M, PATH_ROT_TOL_RAD, _off_path
from trajectories import PoseTrajectory, chain_fn

PATH_TOPIC = "/armangle_node/target_path"
REPO_ROOT = FilePath(__file__).resolve().parents[2]


def _path_publisher(probe):
    if not hasattr(probe, "_path_pub"):
        probe._path_pub = probe.node.create_publisher(
            Path, PATH_TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        wait_until(lambda: probe._path_pub.get_subscription_count() > 0, 10.0, what="the node subscribes target_path")
    return probe._path_pub


def _path_message(pose, total, stamp0_ns, dt=0.01, frame="world", stamped=True):
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp0_ns), 1_000_000_000)
    for t in np.arange(0.0, total + 1e-9, dt):
        r, p = pose(float(t))
        ps = PoseStamped()
        ps.header.frame_id = frame
        if stamped:
            ps.header.stamp.sec, ps.header.stamp.nanosec = divmod(int(stamp0_ns + t * 1e9), 1_000_000_000)
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in p)
        q = kin.quat_from_matrix(r)
        ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w = (
            float(v) for v in q)
        msg.poses.append(ps)
    return msg


def _announce_and_stream(probe, stack, segments):
    """Announce the segments' path, then stream along it; return the
    commands of the motion, the pose function, the duration, the
    diagnostics seen during the motion, and the settled joints."""
    pub = _path_publisher(probe)
    fn, total, pose = chain_fn(segments, 0.0)
    before = stack.node_counter("paths_received") or 0.0
    pub.publish(_path_message(pose, total, probe.node.get_clock().now().nanoseconds))
    probe.wait_diag(lambda d: d.f("paths_received") > before, 5.0)
    t0 = time.monotonic() + 0.05
    fn, total, pose = chain_fn(segments, t0)
    probe.stream_target(fn)
    time.sleep(total + 0.05)
    diags = [d for _, d in probe.diags[NODE_STATUS].since(t0, t0 + total)]
    r_end, p_end = pose(total)
    q_final = stack.wait_settled_on(r_end, p_end, timeout=15.0, require_still=False)
    return probe.commands.since(t0, t0 + total), pose, total, diags, q_final


def test_an_announced_path_is_planned_along_and_followed(probe, stack):
    q0 = probe.current_q()
    probe.stream_q(q0)
    probe.wait_state("tracking", timeout=5)
    qs = [q0] + [poses.rad(q) for q in poses.TOUR_DEG[:2]]
    segments = [PoseTrajectory.between_configs(a, b) for a, b in zip(qs[:-1], qs[1:])]
    planned0 = stack.node_counter("planned_cycles")
    cmds, pose, total, diags, q_final = _announce_and_stream(probe, stack, segments)
    sources = [d.values.get("plan_source") for d in diags]
    assert sources.count("path") >= 0.8 * len(sources), f"plan sources during the motion: {sources}"
    assert all(float(d.values["plan_age_ms"]) < 200.0 for d in diags if d.values.get("plan_source") != "none")
    planned = stack.node_counter("planned_cycles") - planned0
    print(f"path of {total:.1f}s: {planned:.0f} cycles took their λ goal from the plan; "
          f"horizon {diags[-1].values.get('plan_horizon_s')} s, "
          f"mean μ ahead {diags[-1].values.get('plan_mean_mu_ahead')}")
    assert planned > 0.5 * 1000 * total, f"only {planned} planned cycles in {total:.1f} s"
    cp, cr = _off_path(cmds, pose, total)
    assert cp.max() < PATH_POS_TOL_M, f"commands off the path by {cp.max()*1e3:.3f} mm"
    assert cr.max() < PATH_ROT_TOL_RAD, f"commands' orientation off the path by {cr.max():.5f} rad"
    e_p, e_r = kin.pose_error(q_final, *kin.fk(qs[-1]))
    assert e_p < FINAL_POS_TOL_M and math.degrees(e_r) < FINAL_ROT_TOL_DEG, (e_p, math.degrees(e_r))
    stack.assert_sim_clean()


def test_a_bad_path_is_refused_and_an_empty_one_withdraws_it(probe, stack):
    pub = _path_publisher(probe)
    q = probe.current_q()
    r, p = kin.fk(q)
    still = lambda t: (r, p)  # noqa: E731
    rejected = stack.node_counter("rejected_path")
    msg = _path_message(still, 0.05, probe.node.get_clock().now().nanoseconds)
    # stamps that go back in time
    msg.poses[-1].header.stamp.sec -= 10
    pub.publish(msg)
    probe.wait_diag(lambda d: d.f("rejected_path") > rejected, 5.0)
    # a pose in another frame than the path's
    msg = _path_message(still, 0.05, probe.node.get_clock().now().nanoseconds)
    msg.poses[0].header.frame_id = "camera"
    pub.publish(msg)
    probe.wait_diag(lambda d: d.f("rejected_path") > rejected + 1, 5.0)
    # an unknown frame
    pub.publish(_path_message(still, 0.05, probe.node.get_clock().now().nanoseconds, frame="nowhere"))
    probe.wait_diag(lambda d: d.f("rejected_path") > rejected + 2, 5.0)
    # a good path without stamps, then the empty path that withdraws it
    received = stack.node_counter("paths_received")
    pub.publish(_path_message(still, 0.05, 0, stamped=False))
    d = probe.wait_diag(lambda d: d.f("paths_received") > received, 5.0)
    assert float(d.values["target_path_s"]) >= 0.0
    pub.publish(Path(header=msg.header))
    probe.wait_diag(lambda d: float(d.values["target_path_s"]) == 0.0 and d.values["plan_source"] != "path", 5.0)


def test_without_a_path_an_ordinary_stream_is_left_to_the_greedy_rule(probe, stack):
    q0 = probe.current_q()
    r0, p0 = kin.fk(q0)
    p1 = p0 + np.array([0.0, 0.15, 0.0])
    seg = PoseTrajectory.between(r0, p0, r0, p1)
    t0 = time.monotonic() + 0.05
    fn, total, pose = chain_fn([seg], t0)
    probe.stream_target(fn)
    time.sleep(total + 0.05)
    diags = [d for _, d in probe.diags[NODE_STATUS].since(t0 + 0.3, t0 + total - 0.3)]
    sources = [d.values.get("plan_source") for d in diags]
    assert sources and set(sources) == {"none"}, sources
    cp, cr = _off_path(probe.commands.since(t0, t0 + total), pose, total)
    assert cp.max() < PATH_POS_TOL_M, f"commands off the path by {cp.max()*1e3:.3f} mm"
    assert cr.max() < PATH_ROT_TOL_RAD
    stack.wait_settled_on(r0, p1, timeout=15.0, require_still=False)


TRAP = REPO_ROOT / "tests" / "fixtures" / "trap_paths" / "iiwa14_split_interval.json"


def _trap_run(probe, stack, fx, announce):
    """Hold the trap's start (the node repositions to the global μ peak
    there), optionally announce the path, stream its samples verbatim at
    100 Hz, hold the end; return (commands, μ samples, diagnostics, settled
    joints or None) of the stream and the end hold."""
    r0 = kin.matrix_from_quat(fx["start"]["q_xyzw"])
    p0 = np.array(fx["start"]["p"])
    probe.stream_static(p0, fx["start"]["q_xyzw"])
    stack.wait_settled_on(r0, p0, timeout=fx["start_hold_s"] + 10.0)
    samples = fx["samples"]
    if announce:
        pub = _path_publisher(probe)
        before = stack.node_counter("paths_received") or 0.0
        msg = Path()
        msg.header.frame_id = "world"
        stamp0 = probe.node.get_clock().now().nanoseconds
        for s in samples:
            ps = PoseStamped()
            ps.header.frame_id = "world"
            ps.header.stamp.sec, ps.header.stamp.nanosec = divmod(int(stamp0 + s["t_s"] * 1e9), 1_000_000_000)
            ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = s["p"]
            (ps.pose.orientation.x, ps.pose.orientation.y,
             ps.pose.orientation.z, ps.pose.orientation.w) = s["q_xyzw"]
            msg.poses.append(ps)
        pub.publish(msg)
        probe.wait_diag(lambda d: d.f("paths_received") > before, 5.0)
    else:
        _path_publisher(probe).publish(Path(header=Path().header))
        probe.wait_diag(lambda d: float(d.values["target_path_s"]) == 0.0, 5.0)
    rate = fx["rate_hz"]
    total = (len(samples) - 1) / rate
    t0 = time.monotonic() + 0.02

    def fn(t):
        s = samples[min(max(int((t - t0) * rate + 1e-6), 0), len(samples) - 1)]
        return np.array(s["p"]), np.array(s["q_xyzw"]), "world"

    probe.stream_target(fn)
    t1 = t0 + total + fx["end_hold_s"]
    time.sleep(t1 - time.monotonic())
    cmds = probe.commands.since(t0, t1)
    mus = [m for _, m in probe.manipulability.since(t0, t1)]
    diags = [d for _, d in probe.diags[NODE_STATUS].since(t0, t1 + 1.0)]
    r_end = kin.matrix_from_quat(samples[-1]["q_xyzw"])
    p_end = np.array(samples[-1]["p"])
    e_p, e_r = kin.pose_error(probe.current_q(), r_end, p_end)
    return cmds, mus, diags, (e_p, e_r)


def _trap_off_path(cmds, samples):
    """Largest distance [m] of a command's flange from the samples'
    polyline, and its orientation error [rad] at the nearer sample."""
    pts = np.array([s["p"] for s in samples])
    rs = [kin.matrix_from_quat(s["q_xyzw"]) for s in samples]
    seg = pts[1:] - pts[:-1]
    seg_len2 = np.maximum((seg * seg).sum(axis=1), 1e-30)
    worst_p, worst_r = 0.0, 0.0
    for _, q in cmds[::5]:
        r, p = kin.fk(q)
        u = np.clip(((p - pts[:-1]) * seg).sum(axis=1) / seg_len2, 0.0, 1.0)
        d = np.linalg.norm(pts[:-1] + seg * u[:, None] - p, axis=1)
        k = int(np.argmin(d))
        a = min(kin.rotation_angle(r, rs[k]), kin.rotation_angle(r, rs[k + 1]))
        worst_p, worst_r = max(worst_p, d[k]), max(worst_r, a)
    return worst_p, worst_r


def test_an_announced_path_gets_the_arm_out_of_a_greedy_trap(probe, stack):
    """On this path the admissible interval holding λ splits ahead and the
    part the greedy peak leads into closes at A2's limit: with the path
    announced the node reaches the end on the path. Without it the greedy
    rule is trapped (stops on the path, blocked, short of the end) on an
    unloaded host; where the platform takes many of the node's cycles, λ
    travels less per metre of path and the greedy run can miss the trap,
    so here the greedy run is only held to the path and the comparison of
    the two is asserted where it is deterministic, `tests/planned_trap.rs`
    (the same fixture, closed loop without DDS)."""
    fx = json.loads(TRAP.read_text())
    assert fx["robot"] == "kuka_iiwa14_r820"
    cmds_g, mu_g, diags_g, (end_g, _) = _trap_run(probe, stack, fx, announce=False)
    cmds_p, mu_p, diags_p, (end_p, end_pr) = _trap_run(probe, stack, fx, announce=True)
    off_g = _trap_off_path(cmds_g, fx["samples"])
    off_p = _trap_off_path(cmds_p, fx["samples"])
    blocked_g = [d.message for d in diags_g if d.values.get("tracking", "").startswith("blocked")]
    sources_p = {d.values.get("plan_source") for d in diags_p}
    print(f"trap without the path: {end_g*1e3:.1f} mm short of the end, {blocked_g[-1:]}, "
          f"mean μ {np.mean(mu_g):.5f}, commands off the path {off_g[0]*1e3:.4f} mm / {off_g[1]:.5f} rad; "
          f"with it: end {end_p*1e3:.4f} mm, mean μ {np.mean(mu_p):.5f}, off {off_p[0]*1e3:.4f} mm / {off_p[1]:.5f} rad, "
          f"plan sources {sources_p}")
    # without the path: on the path, and where it stops short, blocked
    assert off_g[0] < PATH_POS_TOL_M and off_g[1] < PATH_ROT_TOL_RAD, off_g
    if end_g > 10e-3:
        assert blocked_g, [d.values.get("tracking") for d in diags_g]
    # with it: the end, on the path, and no less μ than a trapped greedy run
    assert "path" in sources_p, sources_p
    assert end_p < FINAL_POS_TOL_M and math.degrees(end_pr) < FINAL_ROT_TOL_DEG, (end_p, end_pr)
    assert off_p[0] < PATH_POS_TOL_M and off_p[1] < PATH_ROT_TOL_RAD, off_p
    if blocked_g:
        assert np.mean(mu_p) >= np.mean(mu_g), (np.mean(mu_p), np.mean(mu_g))
    stack.assert_sim_clean()
