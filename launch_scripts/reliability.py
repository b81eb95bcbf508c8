"""Soak test and scripted fault injection of armangle_node + srs_sim.

Run through launch_scripts/soak.sh and launch_scripts/faults.sh (they build,
set up the venv and enter a private network namespace). Uses the probe of
the rclpy tests (tests/python/rosprobe.py): it checks every command as it
arrives (finite, within the joint limits less the margin) and records
/joint_states, /diagnostics and /srs_sim/limit_violations.

    reliability.py soak --minutes N [--seed S] [--node-arg ARG]...
    reliability.py faults [scenario ...]      # default: all
    reliability.py faults --list

Exit status: 0 if every verdict is PASS.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))

import numpy as np  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

import kin  # noqa: E402
import rosprobe  # noqa: E402
from conftest import ParamClient  # noqa: E402
from report_text import joint_state_account  # noqa: E402
from rosprobe import NODE_STATUS, SIM_STATUS, Series, node_proc, sim_proc, wait_until  # noqa: E402


def command_cycle(b: bytes):
    """The control cycle of a serialized command (layout label `cycle=<n>`), or None."""
    try:
        (ndim,) = struct.unpack_from("<I", b, 4)
        if ndim < 1:
            return None
        (slen,) = struct.unpack_from("<I", b, 8)
        label = b[12:12 + slen - 1].decode()
        return int(label[6:]) if label.startswith("cycle=") else None
    except (ValueError, UnicodeDecodeError, struct.error):
        return None


class Probe(rosprobe.Probe):
    """The test probe, also recording each command's control cycle."""

    def __init__(self, name):
        self.cycles = Series(400_000)
        super().__init__(name)

    def _on_cmd_raw(self, b):
        t = time.monotonic()
        q = rosprobe.decode_float64_multi_array(b)
        self._on_cmd_values(t, q)
        self.cycles.add(t, (command_cycle(b), q))

STARTUP_S = 20.0
# Consecutive commands: the velocity limits over their time gap (+1 ms of
# delivery jitter), 5 % slack for the probe's receive-time noise.
def step_ok(q_a, q_b, dt):
    return bool(np.all(np.abs(q_b - q_a) <= kin.VEL_LIMIT * (max(dt, 0.0) + 0.002) * 1.05 + 1e-9))


def rss_kib(pid) -> int:
    """VmRSS [KiB] of a process (0 if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


# ------------------------------------------------------------------ stack
class Stack:
    """srs_sim + armangle_node started from target/release, one probe."""

    def __init__(self, probe: Probe, tag: str, sim_args=(), node_args=()):
        self.probe = probe
        self.tag = tag
        self.sim = sim_proc(*sim_args, log_name=f"{tag}-srs_sim")
        self.node = node_proc(*node_args, log_name=f"{tag}-armangle_node")

    def start_sim(self):
        t0 = time.monotonic()
        self.sim.start()
        wait_until(lambda: self.probe.joint_states.count_since(t0) > 50 or not self.sim.alive(), STARTUP_S,
                   what="joint states from srs_sim")
        assert self.sim.alive(), f"srs_sim exited:\n{self.sim.log_tail()}"

    def start_node(self):
        t0 = time.monotonic()
        self.node.start()
        wait_until(lambda: (self.probe.diags[NODE_STATUS].count_since(t0) > 0
                            and self.probe.commands.count_since(t0) > 50) or not self.node.alive(),
                   STARTUP_S, what="commands and diagnostics from armangle_node")
        assert self.node.alive(), f"armangle_node exited:\n{self.node.log_tail()}"

    def start(self):
        self.start_sim()
        self.start_node()
        return self

    def stop(self):
        for p in (self.node, self.sim):
            if p.popen is not None:
                p.stop()

    def restart_sim_at(self, q):
        """srs_sim again, starting where the arm was (home_deg = q)."""
        home = ",".join(f"{v:.9f}" for v in np.degrees(q))
        argv = self.sim.argv
        self.sim.argv = [argv[0], "--ros-args", "-p", f"home_deg:=[{home}]"]
        try:
            self.start_sim()
        finally:
            self.sim.argv = argv

    def sim_violations(self) -> float:
        """srs_sim's limit_violations (latest /srs_sim/limit_violations)."""
        lv = self.probe.sim_violations.last()
        return 0.0 if lv is None else float(lv[1])

    def node_diag(self, fresh_after=None, timeout=3.0):
        if fresh_after is None:
            return self.probe.last_diag(NODE_STATUS)
        return self.probe.wait_diag(lambda d: True, timeout, NODE_STATUS, after=fresh_after)


CYCLE_S = 0.001  # the node's default cycle_period_us


def commands_smooth(probe, t0, t1):
    """(ok, detail): consecutive commands received in [t0, t1) within the
    velocity limits over the control cycles between them (each command names
    its cycle, so lost or batched messages do not matter). A cycle count that
    goes backwards is a node restart: not judged here (the scenarios check
    the first command after a restart against the arm)."""
    cmds = probe.cycles.since(t0, t1)
    restarts = 0
    for (ta, (ca, qa)), (tb, (cb, qb)) in zip(cmds, cmds[1:]):
        if qa.shape != (7,) or qb.shape != (7,) or ca is None or cb is None:
            continue
        if cb <= ca:
            restarts += 1
            continue
        lim = kin.VEL_LIMIT * (cb - ca) * CYCLE_S * (1 + 1e-6) + 1e-9
        if np.any(np.abs(qb - qa) > lim):
            return False, (f"command jump {np.degrees(np.abs(qb - qa)).round(4).tolist()} deg over "
                           f"{cb - ca} cycle(s) at t={tb - t0:.3f}s (cycle {cb})")
    return True, f"{len(cmds)} commands within v_max per cycle" + (f" ({restarts} restart)" if restarts else "")


def commands_smooth_received(probe, t0, t1):
    """(ok, detail, largest ratio): consecutive commands as received in [t0, t1), by arrival
    order and without their cycle labels (what a forward_command_controller
    sees), within the velocity limits over one control cycle (1e-6 relative
    for float rounding). A node restart (cycle count going backwards) starts
    a new stream."""
    cmds = probe.cycles.since(t0, t1)
    worst = 0.0
    for (ta, (ca, qa)), (tb, (cb, qb)) in zip(cmds, cmds[1:]):
        if qa.shape != (7,) or qb.shape != (7,):
            continue
        if ca is not None and cb is not None and cb <= ca:
            continue
        ratio = float(np.max(np.abs(qb - qa) / (kin.VEL_LIMIT * CYCLE_S)))
        worst = max(worst, ratio)
        if ratio > 1 + 1e-6:
            return False, (f"received step {np.degrees(np.abs(qb - qa)).round(4).tolist()} deg between consecutive "
                           f"messages at t={tb - t0:.3f}s = {ratio:.2f} x v_max per cycle"), ratio
    return True, f"{len(cmds)} received commands: largest step {worst:.3f} x v_max per cycle", worst


# ----------------------------------------------------------- soak targets
BAD_KINDS = ("nan_position", "inf_position", "nan_quaternion", "zero_quaternion", "non_unit_quaternion",
             "wrong_frame", "huge_position")


class TargetGenerator:
    """Random target stream on /target_pose: smooth random trajectories,
    jumps, unreachable poses, pauses, bad messages, and 1 % of all messages
    corrupted at the byte level (bit flips, truncation, garbage)."""

    def __init__(self, probe: Probe, seed: int, rate_hz=100.0, corrupt_fraction=0.01):
        self.probe = probe
        self.rng = random.Random(seed)
        self.nrng = np.random.default_rng(seed)
        self.period = 1.0 / rate_hz
        self.corrupt_fraction = corrupt_fraction
        self.counts = {"valid": 0, "unreachable": 0, "corrupted": 0, **{k: 0 for k in BAD_KINDS}}
        self.segments = {"smooth": 0, "jump": 0, "unreachable": 0, "bad": 0, "pause": 0, "fast": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="soak-targets", daemon=True)
        self.pub = probe.target_pub

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(5)

    @property
    def sent(self) -> int:
        return sum(self.counts.values())

    def _msg(self, p, qv, frame="world") -> PoseStamped:
        m = PoseStamped()
        m.header.frame_id = frame
        m.header.stamp = self.probe.node.get_clock().now().to_msg()
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = (float(v) for v in qv)
        return m

    def _send(self, p, qv, frame="world", kind="valid"):
        m = self._msg(p, qv, frame)
        if self.rng.random() < self.corrupt_fraction:
            b = bytearray(serialize_message(m))
            how = self.rng.randrange(4)
            if how == 0:  # flip bits
                for _ in range(self.rng.randint(1, 6)):
                    i = self.rng.randrange(len(b))
                    b[i] ^= 1 << self.rng.randrange(8)
            elif how == 1:  # truncate
                b = b[: self.rng.randrange(len(b))]
            elif how == 2:  # random bytes in the payload
                i = self.rng.randrange(4, len(b))
                b[i:] = bytes(self.rng.randrange(256) for _ in range(len(b) - i))
            else:  # garbage appended / huge string length
                b[8:12] = self.rng.randrange(2**32).to_bytes(4, "little")
            self.pub.publish(bytes(b))
            self.counts["corrupted"] += 1
            return
        self.pub.publish(m)
        self.counts[kind] += 1

    def _bad(self, p, qv):
        kind = self.rng.choice(BAD_KINDS)
        p, qv, frame = np.array(p, float), np.array(qv, float), "world"
        if kind == "nan_position":
            p[self.rng.randrange(3)] = math.nan
        elif kind == "inf_position":
            p[self.rng.randrange(3)] = self.rng.choice([math.inf, -math.inf])
        elif kind == "nan_quaternion":
            qv[self.rng.randrange(4)] = math.nan
        elif kind == "zero_quaternion":
            qv[:] = 0.0
        elif kind == "non_unit_quaternion":
            qv *= self.rng.choice([0.5, 1.5, 100.0])
        elif kind == "wrong_frame":
            frame = self.rng.choice(["base_link", "", "tool0", "map"])
        else:
            p = p * 1e12
        self._send(p, qv, frame, kind)

    def _run(self):
        q_base = kin.HOME.copy()
        next_t = time.monotonic()
        while not self._stop.is_set():
            seg = self.rng.choices(["smooth", "jump", "unreachable", "bad", "pause", "fast"],
                                   weights=[45, 20, 8, 8, 7, 12])[0]
            self.segments[seg] += 1
            dur = self.rng.uniform(1.0, 3.0) if seg in ("unreachable", "bad", "pause") else self.rng.uniform(3.0, 12.0)
            if seg in ("smooth", "jump", "fast"):
                # jumps go anywhere; smooth trajectories start near where we are
                q_new = kin.random_config(self.nrng, 15.0)
                q_base = q_new if seg == "jump" else q_base + 0.3 * (q_new - q_base)
            amp = np.radians(self.nrng.uniform(0, 15, 7))
            w = 2 * math.pi * self.nrng.uniform(0.05, 0.4, 7)
            phi = self.nrng.uniform(0, 2 * math.pi, 7)
            period = self.period / 5 if seg == "fast" else self.period
            t_seg = time.monotonic()
            p_un = np.array(self.nrng.uniform(-1, 1, 3))
            p_un = 2.5 * p_un / max(np.linalg.norm(p_un), 1e-6)
            while not self._stop.is_set() and time.monotonic() - t_seg < dur:
                t = time.monotonic() - t_seg
                q = np.clip(q_base + amp * np.sin(w * t + phi) * (seg != "jump"),
                            -(kin.POS_LIMIT - np.radians(5)), kin.POS_LIMIT - np.radians(5))
                p, qv = kin.pose_msg_fields(q)
                if seg == "pause":
                    pass
                elif seg == "unreachable":
                    self._send(p_un, qv, "world", "unreachable")
                elif seg == "bad" or self.rng.random() < 0.02:
                    self._bad(p, qv)
                else:
                    self._send(p, qv)
                next_t += period
                d = next_t - time.monotonic()
                if d > 0:
                    time.sleep(d)
                else:
                    next_t = time.monotonic()


def soak(minutes: float, seed: int, node_args=()) -> int:
    probe = Probe("armangle_soak_probe")
    st = Stack(probe, "soak", node_args=tuple(node_args))
    gen = TargetGenerator(probe, seed)
    verdicts = []
    try:
        st.start()
        node_pid, sim_pid = st.node.pid, st.sim.pid
        gen.start()
        t_start = time.monotonic()
        total_s = minutes * 60.0
        warm_s = min(120.0, 0.2 * total_s)
        rss0 = rss_kib(node_pid)
        rss_sim0 = rss_kib(sim_pid)
        rss_warm = rss_sim_warm = None
        samples = []  # (t, rss, diag values)
        last_report = t_start
        jumps, first_jump, t_checked = 0, None, t_start
        jumps_rx, first_jump_rx = 0, None
        while time.monotonic() - t_start < total_s:
            time.sleep(1.0)
            now = time.monotonic()
            # consecutive commands within v_max per cycle (overlapping windows)
            ok_s, det = commands_smooth(probe, t_checked - 0.05, now)
            # and as received, without the cycle labels
            ok_r, det_r, _ = commands_smooth_received(probe, t_checked - 0.05, now)
            t_checked = now
            if not ok_s:
                jumps += 1
                first_jump = first_jump or det
            if not ok_r:
                jumps_rx += 1
                first_jump_rx = first_jump_rx or det_r
            if not (st.node.alive() and st.sim.alive()):
                break
            if rss_warm is None and now - t_start >= warm_s:
                rss_warm, rss_sim_warm = rss_kib(node_pid), rss_kib(sim_pid)
            d = st.node_diag()
            samples.append((now - t_start, rss_kib(node_pid), dict(d.values) if d else {}))
            if now - last_report >= 60.0:
                last_report = now
                v = samples[-1][2]
                log(f"soak {int((now - t_start) / 60)} min: targets sent {gen.sent}, commands {probe.commands.count}, "
                    f"bad commands {probe.bad_commands}, sim violations {st.sim_violations():.0f}, "
                    f"node RSS {samples[-1][1]} KiB, period error p99/max {v.get('period_error_us_p99')}/"
                    f"{v.get('period_error_us_max')} us, overruns {v.get('overruns')}, state {d.message if d else None}")
        elapsed = time.monotonic() - t_start
        gen.stop()
        # Recovery: a valid reachable target for the final state.
        q_end = kin.random_config(np.random.default_rng(seed + 1), 20.0)
        probe.stream_q(q_end)
        t_rec = time.monotonic()
        try:
            d_rec = probe.wait_state("tracking", timeout=10, after=t_rec)
            recovered = True
        except AssertionError:
            d_rec, recovered = None, False
        time.sleep(2.0)
        probe.stop_stream()
        rss1, rss_sim1 = rss_kib(node_pid), rss_kib(sim_pid)
        d = st.node_diag(fresh_after=time.monotonic(), timeout=3.0) if st.node.alive() else st.node_diag()
        sim_d = probe.last_diag(SIM_STATUS)
        alive = st.node.alive() and st.sim.alive()
        v = d.values if d else {}
        nan_cmds = sum(1 for x in probe.violations if x.what == "non-finite command")
        limit_cmds = sum(1 for x in probe.violations if x.what != "non-finite command")
        sim_viol = st.sim_violations()
        growth = (rss1 - rss_warm) if rss_warm else math.nan

        # overruns per minute (from the cumulative counter on /diagnostics)
        per_min = {}
        for t, _, vals in samples:
            try:
                per_min[int(t // 60)] = float(vals.get("overruns", "nan"))
            except ValueError:
                pass
        prev, hist = 0.0, []
        for m in sorted(per_min):
            hist.append((m, per_min[m] - prev))
            prev = per_min[m]

        print("\n================ soak summary ================")
        print(f"duration                 {elapsed / 60:.1f} min (warm-up {warm_s:.0f} s), seed {seed}")
        print(f"targets sent             {gen.sent}: " + ", ".join(f"{k} {n}" for k, n in gen.counts.items()))
        print(f"segments                 " + ", ".join(f"{k} {n}" for k, n in gen.segments.items()))
        print(f"commands sent (node)     {v.get('commands_published')}  (received by the probe: {probe.commands.count})")
        print(f"targets received (node)  {v.get('targets_received')}; rejected: frame {v.get('rejected_frame')}, "
              f"quaternion {v.get('rejected_quaternion')}, non-finite {v.get('rejected_nonfinite')}")
        print(f"srs_sim limit violations {sim_viol:.0f}  (sim diag: position {sim_d.values.get('position_violations') if sim_d else '?'}, "
              f"velocity {sim_d.values.get('velocity_violations') if sim_d else '?'}, non-finite {sim_d.values.get('nonfinite_commands') if sim_d else '?'})")
        print(f"NaN commands             {nan_cmds}")
        print(f"commands beyond limits   {limit_cmds} (probe check: limits less margin)")
        print(f"velocity-limit jumps     {jumps} one-second windows with a step > v_max per cycle (probe check){'; first: ' + first_jump if first_jump else ''}")
        print(f"received steps           {jumps_rx} one-second windows with a step > v_max over one cycle between consecutive messages as received (no labels){'; first: ' + first_jump_rx if first_jump_rx else ''}")
        print(f"cycles                   {v.get('cycles')}, overruns {v.get('overruns')}, records dropped {v.get('records_dropped')}")
        print(f"period error [us]        p50 {v.get('period_error_us_p50')}  p99 {v.get('period_error_us_p99')}  "
              f"p99.9 {v.get('period_error_us_p99_9')}  max {v.get('period_error_us_max')}")
        print(f"cycle compute [us]       p50 {v.get('cycle_compute_us_p50')}  p99 {v.get('cycle_compute_us_p99')}  max {v.get('cycle_compute_us_max')}")
        print("overruns per minute      " + " ".join(f"{m}:{int(n)}" for m, n in hist))
        print(f"node RSS [KiB]           start {rss0}, after warm-up {rss_warm}, end {rss1}, growth after warm-up {growth:+.0f} KiB")
        print(f"srs_sim RSS [KiB]        start {rss_sim0}, after warm-up {rss_sim_warm}, end {rss_sim1}")
        rss_min = {}
        for t, r, _ in samples:
            rss_min[int(t // 60)] = r
        print("node RSS per minute      " + " ".join(f"{m}:{r}" for m, r in sorted(rss_min.items())))
        print(f"final state              after the soak, a valid target: "
              f"{'tracking after %.1f s' % (d_rec.t - t_rec) if d_rec else 'NOT tracking within 10 s'}; "
              f"2 s after the target stream stopped: {d.message if d else None}; "
              f"processes alive: {alive}; realtime: {v.get('realtime')}")
        verdicts = [
            ("ran the full duration", elapsed >= total_s - 2.0),
            ("both processes alive", alive),
            ("srs_sim limit violations == 0", sim_viol == 0),
            ("NaN commands == 0", nan_cmds == 0),
            ("commands within limits less margin", limit_cmds == 0),
            ("commands within the velocity limits (probe)", jumps == 0),
            ("received steps within v_max per cycle (no labels)", jumps_rx == 0),
            ("node RSS growth after warm-up <= 1 MiB", bool(growth <= 1024)),
            ("tracking again after the soak", recovered),
        ]
    finally:
        gen.stop()
        st.stop()
        probe.close()
    for name, ok in verdicts:
        print(f"{'PASS' if ok else 'FAIL'}  {name}")
    ok = bool(verdicts) and all(ok for _, ok in verdicts)
    print(f"SOAK {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


# ----------------------------------------------------------------- faults
class Fault:
    """One scenario: run(stack, probe) returns (ok, detail)."""

    registry: dict = {}

    def __init__(self, name, ci=False):
        self.name, self.ci = name, ci

    def __call__(self, fn):
        fn.fault_name, fn.ci = self.name, self.ci
        Fault.registry[self.name] = fn
        return fn


def _track_here(st, probe, settle=True, timeout=20.0):
    """Stream the current pose as the target, wait for tracking and (settle)
    until the elbow has stopped moving toward the best arm angle (commands
    still over 0.5 s), so that a fault starts from rest."""
    probe.stream_q(probe.current_q())
    # (after a fault in motion: a jump, braked and moved back in joint space)
    probe.wait_state("tracking", timeout=15, after=time.monotonic())
    if not settle:
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.1)
        qs = [q for _, q in probe.commands.since(time.monotonic() - 0.5)]
        if len(qs) > 100 and float(np.max(np.ptp(np.array(qs), axis=0))) < math.radians(0.01):
            return
    raise AssertionError(f"commands did not come to rest within {timeout}s of tracking a fixed pose")


def _first_command_after(probe, t, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        c = probe.commands.since(t)
        if c:
            return c[0]
        time.sleep(0.01)
    raise AssertionError("no command after the fault")


def _on_target(probe, q1, timeout=10.0):
    """The TCP's distance [m] from FK(q1) once within 1 mm of it, or after
    `timeout` s."""
    deadline = time.monotonic() + timeout
    err = math.inf
    while time.monotonic() < deadline:
        time.sleep(0.2)
        err = float(np.linalg.norm(kin.fk(probe.current_q())[1] - kin.fk(q1)[1]))
        if err < 1e-3:
            break
    return err


@Fault("sim_restart")
def f_sim_restart(st, probe):
    """Kill -9 srs_sim, restart it 1 s later where the arm was."""
    _track_here(st, probe)
    q_last = probe.current_q()
    st.sim.kill()
    t_kill = time.monotonic()
    d = probe.wait_state("holding: joint states missing or stale", timeout=3, after=t_kill)
    time.sleep(1.0)
    t_back = time.monotonic()
    st.restart_sim_at(q_last)
    tc, q_first = _first_command_after(probe, t_back)
    jump = float(np.max(np.abs(q_first - q_last)))
    probe.wait_state("tracking", timeout=5, after=t_back)
    time.sleep(1.0)
    ok_s, det = commands_smooth(probe, tc, time.monotonic())
    ok = jump < math.radians(0.5) and ok_s and st.node.alive()
    return ok, f"held ({d.message}); first command after restart {math.degrees(jump):.3f} deg from the arm; {det}"


@Fault("node_restart")
def f_node_restart(st, probe):
    """Kill -9 the node while the sim holds; restart; no jump."""
    _track_here(st, probe)
    st.node.kill()
    t_kill = time.monotonic()
    time.sleep(1.0)
    js = [q for _, q in probe.joint_states.since(t_kill + 0.2)]
    drift = float(np.max(np.ptp(np.array(js), axis=0))) if js else math.nan
    q_arm = probe.current_q()
    t_back = time.monotonic()
    st.start_node()
    tc, q_first = _first_command_after(probe, t_back)
    jump = float(np.max(np.abs(q_first - q_arm)))
    probe.wait_state("tracking", timeout=5, after=t_back)
    time.sleep(1.0)
    ok_s, det = commands_smooth(probe, tc, time.monotonic())
    ok = jump < math.radians(0.5) and ok_s and drift < math.radians(0.05)
    return ok, (f"sim held (joint drift {math.degrees(drift):.4f} deg while the node was down); first command "
                f"{math.degrees(jump):.3f} deg from the arm; {det}")


@Fault("js_drop", ci=True)
def f_js_drop(st, probe):
    """No /joint_states for 500 ms (SIGSTOP/SIGCONT srs_sim)."""
    _track_here(st, probe)
    q_before = probe.current_q()
    t0 = time.monotonic()
    st.sim.pause()
    time.sleep(0.5)
    st.sim.resume()
    t1 = time.monotonic()
    time.sleep(0.3)
    # by the header stamps (the probe itself may lag behind under load)
    js = probe.js_stamped.since(t0 - 1.0)
    gap = max((b - a for (a, _), (b, _) in zip(js, js[1:])), default=math.nan)
    d = probe.wait_diag(lambda d: True, timeout=3, after=t1)
    probe.wait_state("tracking", timeout=5, after=t1)
    time.sleep(1.0)
    held = [d for _, d in probe.diags[NODE_STATUS].since(t0) if d.state.startswith("holding")]
    ok_s, det = commands_smooth(probe, t0 - 0.5, time.monotonic())
    # no commands while the joint states are stale: a gap in the command cycles
    cyc = [c for _, (c, _) in probe.cycles.since(t0 - 0.5) if c is not None]
    cmd_gap = max((b - a for a, b in zip(cyc, cyc[1:])), default=0) * CYCLE_S
    # The target pose stayed fixed: the TCP must still be on it (the elbow
    # may swing toward the best arm angle meanwhile).
    moved = float(np.linalg.norm(kin.fk(probe.current_q())[1] - kin.fk(q_before)[1]))
    ok = ok_s and st.sim.alive() and st.node.alive() and moved < 5e-4 and gap >= 0.45 and cmd_gap >= 0.2
    return ok, (f"joint-state gap {1e3 * gap:.0f} ms; no commands for {1e3 * cmd_gap:.0f} ms of cycles meanwhile; "
                f"node {'reported holding' if held else 'held between diagnostics'}; "
                f"back to tracking; TCP moved {1e3 * moved:.2f} mm; {det}")


@Fault("sim_stall", ci=True)
def f_sim_stall(st, probe):
    """srs_sim starved for 600 ms (SIGSTOP/SIGCONT) while the arm moves."""
    _track_here(st, probe)
    q0 = probe.current_q()
    # a target 25 deg away on A1 and A2: the arm moves for about a second
    q1 = q0 + np.radians([25.0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    probe.stream_q(q1)
    t_move = time.monotonic()
    wait_until(lambda: len(probe.commands.since(t_move)) > 150, 3.0, what="commands toward the new target")
    st.sim.pause()
    t0 = time.monotonic()
    # longer than joint_state_timeout + the node's re-lock gap (0.25 + 0.2 s)
    time.sleep(0.6)
    st.sim.resume()
    t1 = time.monotonic()
    probe.wait_state("tracking", timeout=5, after=t1)
    # settled on the new target
    err = _on_target(probe, q1)
    ok_s, det = commands_smooth(probe, t_move - 0.5, time.monotonic())
    ok = ok_s and err < 1e-3 and st.sim.alive() and st.node.alive()
    return ok, (f"sim stopped {1e3 * (t1 - t0):.0f} ms, {1e3 * (t0 - t_move):.0f} ms into a move; tracking again; "
                f"TCP {1e3 * err:.2f} mm from the new target; {det}")


JS_GAPS_S = (0.1, 0.26, 0.3, 0.45, 0.6, 2.0)


@Fault("js_gaps", ci=True)
def f_js_gaps(st, probe):
    """Joint-state gaps of 100, 260, 300, 450, 600 and 2000 ms during full-speed moves."""
    details = []
    ok = True
    sign = 1.0
    for gap in JS_GAPS_S:
        _track_here(st, probe)
        q0 = probe.current_q()
        # 40 deg on A1: a joint-space move that reaches A1's velocity limit
        q1 = q0 + np.radians([40.0 * sign, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        sign = -sign
        probe.stream_q(q1)
        t_move = time.monotonic()
        wait_until(lambda: len(probe.commands.since(t_move)) > 300, 3.0, what="commands toward the new target")
        st.sim.pause()
        t0 = time.monotonic()
        time.sleep(gap)
        st.sim.resume()
        t1 = time.monotonic()
        err = _on_target(probe, q1)
        ok_g, det = _continues_through_gap(probe, t_move - 0.2, t0, time.monotonic())
        ok_g = ok_g and err < 1e-3
        ok = ok and ok_g
        details.append(f"{1e3 * gap:.0f} ms: {'ok' if ok_g else 'FAIL'} ({det}; on the target {1e3 * err:.2f} mm)")
        if not (st.sim.alive() and st.node.alive()):
            return False, "; ".join(details) + "; a process died"
    return ok, "; ".join(details)


# The node's default following_error_deg [rad].
FOLLOWING_ERROR_RAD = math.radians(5.0)
FOLLOWING_STATE = "holding: the arm does not follow the commands (following error)"


@Fault("freeze", ci=True)
def f_freeze(st, probe):
    """The arm stops following mid-move (srs_sim freeze:=true for 3 s), then is released."""
    _track_here(st, probe)
    pc = ParamClient(probe, "/srs_sim")
    d0 = st.node_diag(fresh_after=time.monotonic())
    q0 = probe.current_q()
    # 40 deg on A1, away from its nearer limit: a move at A1's velocity limit
    q1 = q0 + np.radians([-40.0 if q0[0] > 0 else 40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    probe.stream_q(q1)
    t_move = time.monotonic()
    wait_until(lambda: len(probe.commands.since(t_move)) > 250, 3.0, what="commands toward the new target")
    [(done, why)] = pc.set(freeze=True)
    assert done, f"srs_sim refused freeze: {why}"
    t_frozen = time.monotonic()
    time.sleep(3.0)
    t_release = time.monotonic()
    [(done, why)] = pc.set(freeze=False)
    assert done, f"srs_sim refused the release: {why}"
    t_released = time.monotonic()
    # the arm as measured while frozen stands still; every command received
    # meanwhile stays within the bound of it (plus what the command can run
    # in the 10 ms that a joint state takes to report it)
    js = np.array([q for _, q in probe.joint_states.since(t_frozen, t_release)])
    q_frozen = js[-1]
    arm_spread = float(np.max(np.ptp(js, axis=0)))
    cmds = np.array([q for _, q in probe.commands.since(t_frozen, t_release)])
    off = np.max(np.abs(cmds - q_frozen), axis=0)
    allowed = FOLLOWING_ERROR_RAD + kin.VEL_LIMIT * 0.010
    held = [d for _, d in probe.diags[NODE_STATUS].since(t_frozen, t_released + 0.5)
            if d.state == FOLLOWING_STATE]
    err = _on_target(probe, q1)
    d1 = st.node_diag(fresh_after=time.monotonic())
    trips = d1.f("following_errors") - d0.f("following_errors")
    ok_g, det = _continues_through_gap(probe, t_move - 0.2, t_frozen, time.monotonic())
    ok = (ok_g and arm_spread < 1e-9 and len(cmds) > 2000 and bool(np.all(off <= allowed)) and held
          and all(d.level == 2 for d in held) and trips >= 1 and err < 1e-3)
    return ok, (f"frozen {1e3 * (t_release - t_frozen):.0f} ms {1e3 * (t_frozen - t_move):.0f} ms into a move "
                f"(the arm moved {math.degrees(arm_spread):.1e} deg meanwhile); {len(cmds)} commands, farthest "
                f"{np.degrees(off).max():.2f} deg from the frozen arm (bound {math.degrees(FOLLOWING_ERROR_RAD):.0f} "
                f"deg + 10 ms at v_max); '{held[0].message if held else None}' at level "
                f"{held[0].level if held else None}; {trips:.0f} re-lock(s); released: on the target "
                f"{1e3 * err:.2f} mm; {det}")


# A re-lock command may differ from the arm by the joint states' own
# staleness (the arm moved on meanwhile) [rad].
RELOCK_TOL_RAD = math.radians(0.5)


def _continues_through_gap(probe, t_a, t_gap, t_b):
    """(ok, detail): every received command continues the previous one
    (within v_max over one cycle), except a re-lock after the gap, which
    must command where the arm was measured (the arm did not follow the
    commands sent before the gap, so continuing them would move it)."""
    cmds = probe.cycles.since(t_a, t_b)
    js = probe.joint_states.since(t_a, t_b)
    js_t = np.array([t for t, _ in js])
    worst, relocks = 0.0, []
    for (ta, (ca, qa)), (tb, (cb, qb)) in zip(cmds, cmds[1:]):
        ratio = float(np.max(np.abs(qb - qa) / (kin.VEL_LIMIT * CYCLE_S)))
        if ratio <= 1 + 1e-6:
            worst = max(worst, ratio)
            continue
        # the arm as measured just before this command was received
        k = int(np.searchsorted(js_t, tb)) - 1
        if tb < t_gap or k < 0:
            return False, f"received step {ratio:.2f} x v_max per cycle at t={tb - t_a:.3f}s"
        off = float(np.max(np.abs(qb - js[k][1])))
        if off > RELOCK_TOL_RAD:
            return False, (f"received step {ratio:.2f} x v_max per cycle at t={tb - t_a:.3f}s, "
                           f"{math.degrees(off):.3f} deg from the arm")
        relocks.append(f"re-lock {math.degrees(float(np.max(np.abs(qb - qa)))):.2f} deg back to the arm "
                       f"({math.degrees(off):.3f} deg off it)")
    return True, (f"{len(cmds)} received commands, largest step {worst:.3f} x v_max per cycle"
                  + (f"; {', '.join(relocks)}" if relocks else ""))


def _restart_pair(st, probe, sim_params):
    """Node and sim stopped; the sim started with sim_params, then the node;
    no target streamed."""
    probe.stop_stream()
    st.stop()
    argv = st.sim.argv
    st.sim.argv = [argv[0], "--ros-args", *[a for kv in sim_params for a in ("-p", kv)]]
    try:
        st.start_sim()
    finally:
        st.sim.argv = argv
    st.start_node()


@Fault("margin_start", ci=True)
def f_margin_start(st, probe):
    """A start inside the margin band (A2 1 deg from its limit): no motion for 5 s without a target."""
    home = np.array(kin.HOME_DEG)
    home[1] = kin.POS_LIMIT_DEG[1] - 1.0  # inside the 2 deg margin band
    q_home = np.radians(home)
    _restart_pair(st, probe, [f"home_deg:=[{','.join(f'{v:.6f}' for v in home)}]"])
    t0 = time.monotonic()
    time.sleep(5.0)
    t1 = time.monotonic()
    cmds = np.array([q for _, q in probe.commands.since(t0, t1)])
    js = np.array([q for _, q in probe.joint_states.since(t0, t1)])
    cmd_motion = float(np.max(np.abs(cmds - q_home))) if len(cmds) else math.nan
    arm_motion = float(np.max(np.abs(js - q_home))) if len(js) else math.nan
    d = st.node_diag(fresh_after=t1)
    ok = len(cmds) > 2500 and cmd_motion < 1e-9 and arm_motion < 1e-9 and d.state == "holding: no target yet"
    # back to the usual start for the next scenario
    st.stop()
    st.start()
    # Holding the measured start is inside the band by construction: not a
    # bad command here (anything else the probe flagged still is).
    probe.violations[:] = [v for v in probe.violations
                           if not np.allclose(np.radians(v.q), q_home, atol=1e-6, rtol=0)]
    return ok, (f"{len(cmds)} commands in 5 s, farthest {math.degrees(cmd_motion):.2e} deg from the start; "
                f"the arm moved {math.degrees(arm_motion):.2e} deg; node '{d.state}'")


@Fault("candle", ci=True)
def f_candle(st, probe):
    """A start at the all-zero candle, twice with different sensor noise: the same branch."""
    branches = []
    for seed in (1, 2):
        _restart_pair(st, probe, ["home_deg:=[0,0,0,0,0,0,0]", "noise_rad:=0.0005", f"seed:={seed}"])
        d = st.node_diag(fresh_after=time.monotonic(), timeout=5.0)
        branches.append(d.values.get("branch"))
    st.stop()
    st.start()
    ok = branches[0] == branches[1] and branches[0] is not None
    return ok, f"branch locked with noise seeds 1 and 2: {branches}"


@Fault("target_freeze", ci=True)
def f_target_freeze(st, probe):
    """The target publisher stops for 2 s, then goes on."""
    _track_here(st, probe)
    probe.stop_stream()
    t0 = time.monotonic()
    d = probe.wait_state("holding: stale target", timeout=3, after=t0)
    t_hold = time.monotonic()
    time.sleep(1.5)
    cmds = probe.commands.since(t_hold + 0.3)
    rate = len(cmds) / max(1e-3, cmds[-1][0] - cmds[0][0]) if len(cmds) > 1 else 0.0
    still = float(np.max(np.ptp(np.array([q for _, q in cmds]), axis=0))) if cmds else math.nan
    t1 = time.monotonic()
    _track_here(st, probe)
    ok_s, det = commands_smooth(probe, t0 - 0.5, time.monotonic())
    ok = ok_s and rate > 500 and still < math.radians(0.05)
    return ok, (f"'{d.message}' after {d.t - t0:.2f}s; commands kept flowing at {rate:.0f}/s, holding still "
                f"(spread {math.degrees(still):.4f} deg); tracking {time.monotonic() - t1:.2f}s after resume; {det}")


# A swing of A1 about the arm's configuration (periodic, so a stream that
# starts over does not jump): the load scenarios judge received commands
# while the arm moves at a third of A1's velocity limit.
SWING_AMP_RAD = math.radians(20.0)
SWING_PERIOD_S = 5.0
# A received stream is judged in motion when its largest step is at least
# this share of v_max per cycle.
IN_MOTION_RATIO = 0.2


def _swing_q(q0, t):
    q = q0.copy()
    q[0] += SWING_AMP_RAD * math.sin(2 * math.pi * t / SWING_PERIOD_S)
    return q


def _stream_swing(probe, q0):
    """Stream the swing about q0 at 100 Hz, starting now."""
    t_start = time.monotonic()

    def at(t):
        p, qv = kin.pose_msg_fields(_swing_q(q0, t - t_start))
        return p, qv, "world"

    probe.stream_target(at)


def _cycles_rate(st, probe, t0, t1):
    """Node cycles per second between two diagnostics at/after t0 and t1."""
    ds = [d for _, d in probe.diags[NODE_STATUS].since(t0, t1)]
    if len(ds) < 2:
        return math.nan
    return (ds[-1].f("cycles") - ds[0].f("cycles")) / max(1e-3, ds[-1].t - ds[0].t)


@Fault("flood", ci=True)
def f_flood(st, probe):
    """/target_pose at 10 kHz for 5 s (valid poses of a swing of A1)."""
    _track_here(st, probe)
    time.sleep(2.5)
    t_b0 = time.monotonic() - 2.5
    t_b1 = time.monotonic()
    rss_before = rss_kib(st.node.pid)
    q = probe.current_q()
    # the swing about the arm, one pose per 0.1 ms of it for one period
    raws = []
    for k in range(int(SWING_PERIOD_S * 10_000)):
        p, qv = kin.pose_msg_fields(_swing_q(q, k / 10_000))
        m = PoseStamped()
        m.header.frame_id = "world"
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = (float(v) for v in qv)
        raws.append(serialize_message(m))
    probe.stop_stream()
    # A separate best-effort publisher, paced at 10 kHz in 1 ms batches.
    pub = probe.node.create_publisher(PoseStamped, "/target_pose", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    time.sleep(0.5)

    def flood(seconds):
        t_start, k = time.monotonic(), 0
        while time.monotonic() - t_start < seconds:
            target = int((time.monotonic() - t_start) * 10_000)
            while k < target:
                pub.publish(raws[k % len(raws)])
                k += 1
            time.sleep(0.0005)
        return k

    # Warm-up flood (the buffers that a 10 kHz stream needs once, which a
    # 2 s warm-up does not always fill), then the measured one.
    flood(5.0)
    rss_warm = rss_kib(st.node.pid)
    d0 = st.node_diag(fresh_after=time.monotonic())
    recv0 = d0.f("targets_received")
    # The bare 1 kHz sleeper (the node's wake-up loop and real-time setup,
    # no work) alongside: what the flooded platform leaves any periodic
    # thread: on a loaded host the flood alone can cost the node about 5 %
    # of its cycles, so the cycle rate is also judged against this.
    base = subprocess.Popen([str(rosprobe.BIN / "armangle"), "rt-latency", "--json", "--seconds", "5.0"],
                            stdout=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    n = flood(5.0)
    t1 = time.monotonic()
    out, _ = base.communicate(timeout=30)
    baseline = json.loads(out.strip().splitlines()[-1])
    d1 = st.node_diag(fresh_after=t1)
    rss_after = rss_kib(st.node.pid)
    probe.node.destroy_publisher(pub)
    rate_sent = n / (t1 - t0)
    got = d1.f("targets_received") - recv0
    cyc_before = _cycles_rate(st, probe, t_b0 - 1.0, t_b1 + 0.5)
    cyc_during = (d1.f("cycles") - d0.f("cycles")) / max(1e-3, d1.t - d0.t)
    dd = lambda k: d1.f(k) - d0.f(k)  # noqa: E731
    slots = dd("cycles") + dd("slots_lost_platform") + dd("slots_lost_own")
    lost_own = dd("slots_lost_own")
    cmds = probe.commands.since(t0 + 0.5, t1)
    cmd_rate = len(cmds) / max(1e-3, t1 - t0 - 0.5)
    _track_here(st, probe)
    ok_s, det = commands_smooth(probe, t0, time.monotonic())
    ok_r, det_r, worst_r = commands_smooth_received(probe, t0, t1)
    growth = rss_after - rss_warm
    # The flood may not cost the node's own work its period (own-overrun
    # slots, e.g. from contention with the I/O thread), nor leave the node
    # much less of the platform than the bare sleeper got meanwhile (the
    # same 0.9 as test_rate.py). Or: the node ran at >= 95 % of its rate
    # before the flood.
    ok_cycles = cyc_during >= 0.95 * cyc_before or cyc_during >= 0.9 * baseline["wakeups_per_s"]
    ok = (ok_s and ok_r and worst_r >= IN_MOTION_RATIO and rate_sent >= 9_000 and ok_cycles and lost_own <= 0.01 * slots and growth <= 1024
          and st.node.alive())
    return ok, (f"sent {n} targets at {rate_sent:.0f}/s, node accepted {got:.0f}; node cycles/s before "
                f"{cyc_before:.0f}, during {cyc_during:.0f} (a bare 1 kHz sleeper alongside "
                f"{baseline['wakeups_per_s']:.0f}/s, late p99 {baseline['period_error_us_p99']:.0f} us); slots "
                f"{slots:.0f}, lost {dd('slots_lost_platform'):.0f} to the platform and {lost_own:.0f} to own "
                f"overruns; commands received {cmd_rate:.0f}/s; overruns "
                f"{d0.f('overruns'):.0f} -> {d1.f('overruns'):.0f}; node RSS {rss_before} KiB before, {rss_warm} "
                f"after a 5 s warm-up flood, {rss_after} after the 5 s flood ({growth:+d} KiB); {det}; as received: {det_r}")


def _hog(n=2):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True) for _ in range(n)]


@Fault("cpu_hog")
def f_cpu_hog(st, probe):
    """A busy loop on each of the 2 cores for 10 s while A1 swings; period error before/during."""
    # Fresh node for each window: its timing histogram is cumulative.
    _track_here(st, probe)
    st.node.stop()
    st.start_node()
    _track_here(st, probe)
    time.sleep(10.0)
    d_before = st.node_diag(fresh_after=time.monotonic())
    st.node.stop()
    st.start_node()
    _track_here(st, probe)
    _stream_swing(probe, probe.current_q())
    t0 = time.monotonic()
    d_start = st.node_diag(fresh_after=t0)
    hogs = _hog(2)
    try:
        time.sleep(10.0)
        d_during = st.node_diag(fresh_after=time.monotonic())
    finally:
        for h in hogs:
            h.kill()
            h.wait(5)
    t1 = time.monotonic()
    cyc = (d_during.f("cycles") - d_start.f("cycles")) / max(1e-3, d_during.t - d_start.t)
    cmds = probe.commands.since(t0 + 0.5, t1)
    cmd_rate = len(cmds) / max(1e-3, t1 - t0 - 0.5)
    ok_s, det = commands_smooth(probe, t0, t1)
    ok_r, det_r, worst_r = commands_smooth_received(probe, t0, t1)
    _track_here(st, probe, settle=False)
    f = lambda d, k: d.values.get(k)  # noqa: E731
    ok = ok_s and ok_r and worst_r >= IN_MOTION_RATIO and st.node.alive() and st.sim.alive() and cyc >= 900
    return ok, (f"period error p99/max [us]: before {f(d_before, 'period_error_us_p99')}/{f(d_before, 'period_error_us_max')}, "
                f"during the hog {f(d_during, 'period_error_us_p99')}/{f(d_during, 'period_error_us_max')} "
                f"(overruns {f(d_during, 'overruns')}); node cycles/s during {cyc:.0f}; commands received "
                f"{cmd_rate:.0f}/s; realtime: {f(d_during, 'realtime')}; {det}; as received: {det_r}")


@Fault("bad_joint_states", ci=True)
def f_bad_joint_states(st, probe):
    """Joint states with wrong names and wrong lengths mixed into the stream
    (200/s on top of srs_sim's), then alone for 1 s (sim paused)."""
    _track_here(st, probe)
    d0 = st.node_diag(fresh_after=time.monotonic())
    rej0 = d0.f("rejected_joint_state")
    q = probe.current_q()
    names = list(kin.JOINT_NAMES)
    # (kind, names, positions); all but one are malformed and must be
    # rejected. The one with an eighth joint besides the seven is a valid
    # state (as from a broadcaster that also reports a gripper): the node
    # ignores other joints and accepts it, at the current positions.
    bad = [
        ("too short", names[:6], q[:6]),
        ("an extra joint", names + ["joint_a8"], list(q) + [0.0]),
        ("fewer positions than names", names, list(q[:5])),
        ("wrong names", [n.upper() for n in names], q),
        ("duplicate names", ["joint_a1"] * 7, q),
        ("empty", [], []),
        ("NaN", names, [q[0] + 1.0] + list(q[1:6]) + [math.nan]),
    ]
    must_reject = {kind for kind, _, _ in bad} - {"an extra joint"}
    sent = {kind: 0 for kind, _, _ in bad}
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < 3.0:
        kind, nm, pos = bad[k % len(bad)]
        probe.publish_joint_state(nm, pos)
        sent[kind] += 1
        k += 1
        time.sleep(0.005)
    t_mix = time.monotonic()
    st.sim.pause()
    t_alone = time.monotonic()
    while time.monotonic() - t_alone < 1.0:
        kind, nm, pos = bad[k % len(bad)]
        probe.publish_joint_state(nm, pos)
        sent[kind] += 1
        k += 1
        time.sleep(0.005)
    held = probe.wait_state("holding: joint states missing or stale", timeout=2, after=t_alone)
    st.sim.resume()
    t1 = time.monotonic()
    probe.wait_state("tracking", timeout=5, after=t1)
    d1 = st.node_diag(fresh_after=time.monotonic())
    ok_s, det = commands_smooth(probe, t0, time.monotonic())
    mixed_states = {d.state for _, d in probe.diags[NODE_STATUS].since(t0 + 1.0, t_mix)}
    rej = d1.f("rejected_joint_state") - rej0
    ok_count, account = joint_state_account(sent, must_reject, rej)
    ok = ok_s and ok_count and rej > 0 and mixed_states <= {"tracking"} and held is not None
    return ok, (f"{account}; state while mixed with valid ones "
                f"{sorted(mixed_states)}; bad ones alone -> '{held.message if held else None}'; recovered; {det}")


@Fault("wrong_frame")
def f_wrong_frame(st, probe):
    """Targets in other frames (base_link, tool0, empty, map) for 2 s."""
    _track_here(st, probe)
    d0 = st.node_diag(fresh_after=time.monotonic())
    rej0 = d0.f("rejected_frame")
    q = probe.current_q()
    q_off = np.clip(q + np.radians(20), -(kin.POS_LIMIT - 0.2), kin.POS_LIMIT - 0.2)
    p, qv = kin.pose_msg_fields(q_off)  # a different pose: it must not be followed
    frames = ["base_link", "tool0", "", "map", "World", "world "]
    probe.stop_stream()
    tcp_before = kin.fk(probe.commands.last()[1])[1]
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < 2.0:
        probe.publish_pose(p, qv, frames[k % len(frames)])
        k += 1
        time.sleep(0.01)
    d = probe.wait_diag(lambda d: True, timeout=3, after=time.monotonic())
    # the TCP of every command stayed where it was (the other-frame pose is not followed)
    moved = max((float(np.linalg.norm(kin.fk(c)[1] - tcp_before)) for _, c in probe.commands.since(t0)), default=math.nan)
    _track_here(st, probe)
    ok_s, det = commands_smooth(probe, t0, time.monotonic())
    rej = d.f("rejected_frame") - rej0
    ok = ok_s and rej >= 0.9 * k and moved < 5e-4 and d.state == "holding: stale target"
    return ok, (f"{k} targets in other frames, {rej:.0f} rejected; state '{d.message}'; TCP of the commands moved "
                f"{1e3 * moved:.3f} mm; {det}")


def faults(names: list[str], ci_only: bool) -> int:
    if not names:
        names = [n for n, f in Fault.registry.items() if f.ci or not ci_only]
    unknown = [n for n in names if n not in Fault.registry]
    if unknown:
        print(f"unknown scenario(s) {unknown}; known: {list(Fault.registry)}")
        return 2
    probe = Probe("armangle_faults_probe")
    st = Stack(probe, "faults")
    results = []
    try:
        st.start()
        for n in names:
            fn = Fault.registry[n]
            log(f"--- {n}: {fn.__doc__.splitlines()[0]}")
            v0 = st.sim_violations()
            bad0 = len(probe.violations)
            t0 = time.monotonic()
            try:
                if not st.sim.alive():
                    st.restart_sim_at(probe.current_q())
                if not st.node.alive():
                    st.start_node()
                ok, detail = fn(st, probe)
            except AssertionError as e:
                ok, detail = False, f"assertion: {e}"
            time.sleep(0.3)
            # srs_sim's counter restarts with the sim: compare per instance
            v1 = st.sim_violations()
            new_bad = probe.violations[bad0:]
            if new_bad:
                ok, detail = False, f"{len(new_bad)} bad commands, first {new_bad[0]}; " + detail
            if v1 > v0 and n != "sim_restart":
                ok, detail = False, f"srs_sim limit violations {v0:.0f} -> {v1:.0f}; " + detail
            if n == "sim_restart" and v1 > 0:
                ok, detail = False, f"restarted srs_sim counted {v1:.0f} violations; " + detail
            dt = time.monotonic() - t0
            results.append((n, ok, dt, detail))
            print(f"{'PASS' if ok else 'FAIL'}  {n:<17} ({dt:4.1f}s) {detail}", flush=True)
    finally:
        probe.stop_stream()
        st.stop()
        probe.close()
    print("\n================ fault injection ================")
    for n, ok, dt, detail in results:
        print(f"{'PASS' if ok else 'FAIL'}  {n:<17} {dt:5.1f}s")
    n_pass = sum(ok for _, ok, _, _ in results)
    print(f"{n_pass} passed, {len(results) - n_pass} failed")
    return 0 if results and n_pass == len(results) else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("soak")
    s.add_argument("--minutes", type=float, default=10.0)
    s.add_argument("--seed", type=int, default=int(time.time()) % 100000)
    s.add_argument("--node-arg", action="append", default=[],
                   help="extra --ros-args argument for the node (repeatable), e.g. -p lock_memory:=false")
    f = sub.add_parser("faults")
    f.add_argument("scenario", nargs="*")
    f.add_argument("--ci", action="store_true", help="only the short CI subset")
    f.add_argument("--list", action="store_true")
    a = ap.parse_args()
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        sys.exit("run through launch_scripts/soak.sh / faults.sh (private netns, LOCALHOST discovery)")
    if a.cmd == "soak":
        sys.exit(soak(a.minutes, a.seed, a.node_arg))
    if a.list:
        for n, fn in Fault.registry.items():
            print(f"{n:<17} {'[ci] ' if fn.ci else '     '}{fn.__doc__.splitlines()[0]}")
        sys.exit(0)
    sys.exit(faults(a.scenario, a.ci))


if __name__ == "__main__":
    main()
