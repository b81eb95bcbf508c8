"""~/markers: the null space drawn for RViz (visualization_msgs/MarkerArray).

Judged against what the node publishes elsewhere and against the
independent numpy kinematics (kin.py), on the arm holding still on the
pose of its start configuration (whose self-motion has inadmissible arcs):

- every array starts with DELETEALL, (ns, id) pairs are unique, every
  marker is in the base frame `world`;
- the elbow circle has one point per sample of ~/null_space_profile (plus
  the closing point) and one colour per point; a point is grey and
  translucent exactly where the profile's μ is NaN (inadmissible), else
  opaque, and its green channel rises with μ (the documented colour map);
- each circle point is the elbow of a configuration on the numpy-traced
  self-motion of the pose, with that configuration's μ, and is grey exactly
  where that configuration violates the joint limits less the margin (away
  from the boundaries of the admissible arcs);
- the current-elbow sphere and the arm's link strip are FK (numpy) of the
  latest command; the label carries λ (as on /diagnostics), μ and the state;
- the arrays are stamped markers_rate_hz apart (20 Hz, read-only), and at
  least half of them reach the probe;
- without a valid target the circle vanishes and only the arm remains.
"""

import math
import re
import time

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

import kin
from rosprobe import Series

MARKERS_TOPIC = "/armangle_node/markers"
PROFILE_TOPIC = "/armangle_node/null_space_profile"
BASE_FRAME = "world"
RATE_HZ = 20.0
# The node's rate is judged by the header stamps of the arrays received (the
# node's publish times): their median spacing. What reaches this probe is
# judged only against gross loss: the writer is keep-last 1, so a newer array
# supersedes one not yet acknowledged, and on a loaded 2-core machine (at a
# load average of 13, 13-16 of 20 arrays/s arrive) the rclpy probe lags
# behind.
MIN_RECEIVED_FRACTION = 0.5
# Header stamps of consecutive arrays: median period within this of 1/rate [s].
STAMP_PERIOD_TOL_S = 0.003
# Current elbow / arm links vs numpy FK of the latest command [m]. The arm is
# still (joint motion < 0.01° over 0.5 s before the window), so which of the
# commands around the marker's time is taken changes FK by far less.
FK_TOL_M = 1e-3
# A circle point vs the nearest elbow of the traced self-motion [m]: the
# trace (0.01 rad joint-space steps) puts its elbows a few mm apart.
ON_LOOP_TOL_M = 5e-3
# μ of a circle point vs μ (numpy) of the nearest traced configuration.
MU_REL_TOL = 0.02
# Colour comparisons (float32 on the wire).
COLOR_TOL = 1e-5
# Label λ vs /diagnostics lambda_deg [deg] (the arm is still).
LABEL_LAMBDA_TOL_DEG = 0.05


def _by_ns(arr):
    return {m.ns: m for m in arr.markers if m.action != Marker.DELETEALL}


def _xyz(p):
    return np.array([p.x, p.y, p.z])


def _rgba(c):
    return np.array([c.r, c.g, c.b, c.a])


def _is_grey(c):
    return abs(c.r - c.g) < COLOR_TOL and abs(c.g - c.b) < COLOR_TOL and c.a < 0.5


@pytest.fixture(scope="module")
def feeds(probe, stack):
    """MarkerArrays and full null-space profiles with receive times."""
    markers = Series(2000)
    profiles = Series(500)
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    subs = [
        probe.node.create_subscription(MarkerArray, MARKERS_TOPIC,
                                       lambda m: markers.add(time.monotonic(), m), qos),
        probe.node.create_subscription(Float64MultiArray, PROFILE_TOPIC,
                                       lambda m: profiles.add(time.monotonic(), np.array(m.data)), qos),
    ]
    yield markers, profiles
    for s in subs:
        probe.node.destroy_subscription(s)


@pytest.fixture(scope="module")
def settled(probe, stack, feeds):
    """Hold the start pose until λ has settled on its goal; returns the
    settled joint state."""
    q0 = probe.current_q()
    probe.stream_q(q0)
    probe.wait_state("tracking", timeout=5)
    deadline = time.monotonic() + 30.0
    prev = None
    while True:
        d = probe.next_diag(3)
        lam, goal = d.f("lambda_deg"), d.f("lambda_goal_deg")
        ok = d.state == "tracking" and abs(lam - goal) < 0.05
        if ok and prev is not None and abs(prev - lam) < 0.05:
            break
        prev = lam if ok else None
        assert time.monotonic() < deadline, f"λ did not settle within 30 s: {d.values}"
    r_t, p_t = kin.fk(q0)
    return stack.wait_settled_on(r_t, p_t, timeout=10.0)


def _window(feeds, seconds):
    markers, profiles = feeds
    t0 = time.monotonic()
    time.sleep(seconds)
    return markers.since(t0), profiles.since(t0 - 0.3)


def test_markers_follow_mu_and_kinematics(probe, stack, feeds, settled):
    arrays, profs = _window(feeds, 1.0)
    assert arrays, f"no MarkerArray on {MARKERS_TOPIC} within 1 s"
    assert len(profs) >= 2, f"only {len(profs)} null-space profiles"
    prof = profs[-1][1]
    # Steady state: the profile does not change (precondition of comparing
    # a marker array with any profile of the window).
    for _, p in profs:
        assert p.shape == prof.shape and np.allclose(p, prof, rtol=1e-9, equal_nan=True), \
            (f"profile changed while still: NaN {np.isnan(p).sum()} vs {np.isnan(prof).sum()}, "
             f"differing samples {np.where(~np.isclose(p, prof, rtol=1e-9, equal_nan=True))[0].tolist()[:20]}, "
             f"max diff {np.nanmax(np.abs(p - prof))}")
    t_m, arr = arrays[-1]

    # ---- structure
    assert arr.markers[0].action == Marker.DELETEALL, "the array must start with DELETEALL"
    keys = [(m.ns, m.id) for m in arr.markers[1:]]
    assert len(keys) == len(set(keys)), f"duplicate (ns, id): {keys}"
    assert all(m.action == Marker.ADD for m in arr.markers[1:])
    frames = {m.header.frame_id for m in arr.markers}
    assert frames == {BASE_FRAME}, f"frames {frames}, expected the base frame {BASE_FRAME!r}"
    ns = _by_ns(arr)
    for want in ("elbow_circle", "shoulder_wrist_axis", "elbow_current", "elbow_goal", "label", "arm"):
        assert want in ns, f"no {want!r} marker in {sorted(ns)}"

    # ---- circle vs the published profile
    c = ns["elbow_circle"]
    assert c.type in (Marker.LINE_STRIP, Marker.SPHERE_LIST)
    n = len(prof)
    assert len(c.points) == n + 1, f"{len(c.points)} circle points for {n} profile samples (+1 closing)"
    assert len(c.colors) == len(c.points)
    pts = np.array([_xyz(p) for p in c.points])
    assert np.allclose(pts[0], pts[-1]), "the circle is not closed"
    assert np.all(np.isfinite(pts))
    bad = [k for k in range(n) if np.isnan(prof[k]) != _is_grey(c.colors[k])]
    assert not bad, (f"{len(bad)} circle points grey where admissible or coloured where inadmissible, "
                     f"first k={bad[0]}: mu {prof[bad[0]]}, colour {_rgba(c.colors[bad[0]])}")
    adm = np.isfinite(prof)
    assert adm.any() and not adm.all(), f"test precondition: the start pose has {adm.sum()}/{n} admissible samples"
    assert all(c.colors[k].a > 0.99 for k in range(n) if adm[k]), "admissible points must be opaque"
    order = sorted((k for k in range(n) if adm[k]), key=lambda k: prof[k])
    green = np.array([c.colors[k].g for k in order])
    drops = np.where(np.diff(green) < -COLOR_TOL)[0]
    assert len(drops) == 0, (f"green falls while μ rises: μ {prof[order[drops[0]]]:.6f} → "
                             f"{prof[order[drops[0] + 1]]:.6f}, green {green[drops[0]]:.4f} → {green[drops[0] + 1]:.4f}")
    assert green[-1] > green[0] + 0.05, f"colour does not vary with μ ({prof[order[0]]:.4f}..{prof[order[-1]]:.4f})"

    # ---- circle vs the numpy self-motion of the pose
    q_js = settled
    loop = kin.trace_self_motion(q_js, step=0.01, margin=None)
    assert loop.full_loop, f"numpy self-motion did not close: {loop.ends}"
    elbows = np.array([kin.chain(q).e for q in loop.qs])
    ok_kin = np.array([kin.within_limits(kin.wrap(q)) for q in loop.qs])
    near = np.array([int(np.argmin(np.linalg.norm(elbows - p, axis=1))) for p in pts[:n]])
    dist = np.linalg.norm(elbows[near] - pts[:n], axis=1)
    assert dist.max() < ON_LOOP_TOL_M, (f"circle point {int(dist.argmax())} is {dist.max()*1e3:.1f} mm from every "
                                        f"elbow of the self-motion")
    mu_err = [abs(loop.mus[near[k]] - prof[k]) / loop.mus[near[k]] for k in range(n) if adm[k]]
    assert max(mu_err) < MU_REL_TOL, f"circle μ differs from numpy μ at its elbow by up to {100*max(mu_err):.2f}%"
    # admissibility, away from the arcs' ends (2 samples either side)
    interior = [k for k in range(n) if all(adm[(k + j) % n] == adm[k] for j in range(-2, 3))]
    mismatch = [k for k in interior if bool(ok_kin[near[k]]) != bool(adm[k])]
    assert not mismatch, (f"{len(mismatch)} circle points whose numpy configuration's admissibility differs, "
                          f"first k={mismatch[0]} (node admissible: {bool(adm[mismatch[0]])})")

    # ---- current elbow, arm links, goal: FK of the latest command
    cmds = probe.commands.since(t_m - 0.5, t_m)
    assert cmds, "no command before the marker array"
    q_cmd = cmds[-1][1]
    ch = kin.chain(q_cmd)
    e = ns["elbow_current"]
    assert e.type == Marker.SPHERE
    err = np.linalg.norm(_xyz(e.pose.position) - ch.e)
    assert err < FK_TOL_M, f"current elbow {err*1e3:.2f} mm from FK(command)"
    a = ns["arm"]
    assert a.type == Marker.LINE_STRIP and len(a.points) == 5
    want = np.array([np.zeros(3), ch.s, ch.e, ch.w, ch.p])
    err = np.linalg.norm(np.array([_xyz(p) for p in a.points]) - want, axis=1)
    assert err.max() < FK_TOL_M, f"arm links (base, S, E, W, flange) off FK(command) by {np.round(err*1e3, 2)} mm"
    ax = ns["shoulder_wrist_axis"]
    err = np.linalg.norm(np.array([_xyz(p) for p in ax.points]) - np.array([ch.s, ch.w]), axis=1)
    assert err.max() < FK_TOL_M, f"shoulder–wrist axis off FK by {np.round(err*1e3, 2)} mm"
    # λ has settled on its goal: the chosen optimum is the current elbow
    g = _xyz(ns["elbow_goal"].pose.position)
    assert np.linalg.norm(g - ch.e) < 2e-3, f"goal elbow {np.linalg.norm(g - ch.e)*1e3:.1f} mm from the current one"
    assert np.min(np.linalg.norm(pts - g, axis=1)) < ON_LOOP_TOL_M, "goal elbow is not on the circle"
    if "elbow_global_optimum" in ns:
        gg = _xyz(ns["elbow_global_optimum"].pose.position)
        assert np.min(np.linalg.norm(pts - gg, axis=1)) < ON_LOOP_TOL_M, "global optimum is not on the circle"
        assert np.linalg.norm(gg - g) > 1e-3, "the global optimum is drawn although it is the goal"

    # ---- label
    lab = ns["label"]
    assert lab.type == Marker.TEXT_VIEW_FACING
    m_l = re.search(r"lambda = (-?\d+\.\d+) deg", lab.text)
    m_mu = re.search(r"mu = (\d+\.\d+)", lab.text)
    assert m_l and m_mu and "tracking" in lab.text, f"label {lab.text!r}"
    d = probe.next_diag()
    assert abs(float(m_l.group(1)) - d.f("lambda_deg")) < LABEL_LAMBDA_TOL_DEG, (lab.text, d.values.get("lambda_deg"))
    assert math.isclose(float(m_mu.group(1)), kin.mu(q_cmd), rel_tol=0.01), (lab.text, kin.mu(q_cmd))
    print(f"markers: {n} circle samples, {int(adm.sum())} admissible, circle-elbow max {dist.max()*1e3:.2f} mm, "
          f"mu err max {100*max(mu_err):.3f}%, label {lab.text!r}")


def test_markers_rate(probe, stack, feeds, settled):
    arrays, _ = _window(feeds, 3.0)
    rate = len(arrays) / 3.0
    stamps = np.array([m.markers[0].header.stamp.sec + 1e-9 * m.markers[0].header.stamp.nanosec for _, m in arrays])
    dst = np.diff(stamps)
    per = float(np.median(dst))
    print(f"markers: received {rate:.1f}/s; stamp period median {per*1e3:.1f} ms, max {dst.max()*1e3:.1f} ms, "
          f"{int(np.sum(dst > 1.5 / RATE_HZ))} gaps > 1.5 periods; span {stamps[-1]-stamps[0]:.2f} s")
    assert rate >= MIN_RECEIVED_FRACTION * RATE_HZ, f"only {rate:.1f} MarkerArrays/s received, expected {RATE_HZ}"
    assert len(set(stamps.tolist())) == len(stamps), "the same array received twice"
    assert abs(per - 1.0 / RATE_HZ) < STAMP_PERIOD_TOL_S, f"median stamp period {per*1e3:.1f} ms"
    # Lifetime: long enough not to flicker between messages.
    life = [m.lifetime.sec + 1e-9 * m.lifetime.nanosec for m in arrays[-1][1].markers[1:]]
    assert min(life) > 2.0 / RATE_HZ, f"marker lifetime {min(life)} s shorter than two periods"


def test_markers_rate_parameter(params):
    assert params.get("markers_rate_hz") == [RATE_HZ]
    (ok, reason), = params.set(markers_rate_hz=5.0)
    assert not ok and "read-only" in reason, reason
    (desc,) = params.describe("markers_rate_hz")
    assert desc.read_only


def test_circle_vanishes_without_target(probe, stack, feeds, settled):
    probe.stop_stream()
    probe.wait_diag(lambda d: d.state.startswith("holding"), timeout=5.0)
    arrays, _ = _window(feeds, 0.5)
    assert arrays, "no MarkerArray while holding"
    ns = _by_ns(arrays[-1][1])
    assert arrays[-1][1].markers[0].action == Marker.DELETEALL
    assert "elbow_circle" not in ns and "elbow_goal" not in ns, f"stale null-space markers while holding: {sorted(ns)}"
    assert "arm" in ns and "elbow_current" in ns, sorted(ns)
    assert "holding" in ns["label"].text, ns["label"].text
