"""Process control of the real binaries and one rclpy probe node that
watches and drives them.

`Proc` starts a binary in its own session (so signals hit only it), logs
to a file, and stops/pauses/resumes it by PID. `Probe` is a single rclpy
node spun in a background thread: it records /forward_position_controller/
commands, /joint_states, /diagnostics and the node's telemetry with receive
times, checks every command as it arrives (finite, within the joint limits
less the margin), and streams a target pose (or a function of time) at a
fixed rate on /target_pose.
"""

from __future__ import annotations

import collections
import math
import os
import shlex
import signal
import struct
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

import kin

REPO = Path(__file__).resolve().parents[2]
BIN = REPO / "target" / "release"
LOG_DIR = REPO / "out" / "test-logs"
NODE_STATUS = "armangle_node"
SIM_STATUS = "srs_sim"
# A command may exceed the limits less margin by no more than float noise.
LIMIT_TOL = 1e-9


# ------------------------------------------------------------- processes
class Proc:
    """One binary, started in its own session; stopped only by its PID."""

    def __init__(self, name: str, argv: list[str], log_name: str | None = None):
        self.name = name
        self.argv = argv
        self.log_path = LOG_DIR / f"{log_name or name}.log"
        self.popen: subprocess.Popen | None = None
        self.starts = 0

    def start(self):
        assert self.popen is None or self.popen.poll() is not None, f"{self.name} already running"
        LOG_DIR.mkdir(parents=True, exist_ok=True)
        mode = "a" if self.starts else "w"
        self._log = open(self.log_path, mode)
        self._log.write(f"\n===== start {self.starts}: {' '.join(self.argv)}\n")
        self._log.flush()
        env = dict(os.environ)
        env.setdefault("RUST_LOG", "info,rustdds=error,ros2_client=warn")
        env.setdefault("RUST_BACKTRACE", "1")
        self.popen = subprocess.Popen(
            self.argv, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True, env=env,
        )
        self.starts += 1
        return self

    @property
    def pid(self):
        return self.popen.pid if self.popen else None

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def returncode(self):
        return None if self.popen is None else self.popen.poll()

    def _signal(self, sig):
        if self.alive():
            try:
                os.kill(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def pause(self):
        self._signal(signal.SIGSTOP)

    def resume(self):
        self._signal(signal.SIGCONT)

    def stop(self, timeout=5.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL. Returns the exit code."""
        if self.popen is None:
            return None
        if self._log.closed:
            return self.popen.returncode
        self.resume()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.popen.poll() is not None:
                break
            self._signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        rc = self.popen.wait(5)
        try:
            # A wrapper (ARMANGLE_NODE_PREFIX, e.g. heaptrack) may exit and
            # leave the binary running: end the rest of its own session too.
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self._log.write(f"===== exited with {rc}\n")
        self._log.close()
        return rc

    def kill(self):
        """SIGKILL (a crash, as far as the peers can tell)."""
        self._signal(signal.SIGKILL)
        if self.popen:
            self.popen.wait(5)

    def log_tail(self, n=40) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join(lines[-n:])


def node_proc(*ros_args: str, log_name="armangle_node", extra: list[str] | None = None) -> Proc:
    # ARMANGLE_NODE_PREFIX runs the node under a diagnostic wrapper, e.g.
    # "heaptrack -o out/heap" for a soak's allocation profile.
    prefix = shlex.split(os.environ.get("ARMANGLE_NODE_PREFIX", ""))
    argv = [*prefix, str(BIN / "armangle_node"), *(extra or [])]
    if ros_args:
        argv += ["--ros-args", *ros_args]
    return Proc("armangle_node", argv, log_name)


def sim_proc(*ros_args: str, log_name="srs_sim") -> Proc:
    argv = [str(BIN / "srs_sim")]
    if ros_args:
        argv += ["--ros-args", *ros_args]
    return Proc("srs_sim", argv, log_name)


# ------------------------------------------------------- raw CDR decoding
# The two 1 kHz streams are taken raw and decoded here: rclpy's executor and
# message conversion cost ~0.3 ms per message, which on a 2-core machine is
# more than the node and the simulator together.
def _cdr_align(o: int, n: int, max_align: int) -> int:
    n = min(n, max_align)
    return 4 + ((o - 4 + n - 1) // n) * n


def _cdr_max_align(b: bytes) -> int:
    # encapsulation id: 0x0000/0x0001 = CDR (XCDR1), 0x0006..0x000b = XCDR2
    return 8 if b[1] in (0, 1) else 4


def decode_float64_multi_array(b: bytes, labels=None) -> np.ndarray:
    """std_msgs/Float64MultiArray.data from its serialized form; the
    layout's dimension labels are appended to `labels` if given."""
    ma = _cdr_max_align(b)
    o = 4
    (ndim,) = struct.unpack_from("<I", b, o)
    o += 4
    for _ in range(ndim):
        (slen,) = struct.unpack_from("<I", b, o)
        if labels is not None:
            labels.append(b[o + 4:o + 3 + slen].decode(errors="replace"))
        o = _cdr_align(o + 4 + slen, 4, ma) + 8  # label, size, stride
    o += 4  # data_offset
    (n,) = struct.unpack_from("<I", b, o)
    o = _cdr_align(o + 4, 8, ma)
    return np.frombuffer(b, "<f8", n, o).copy()


def command_cycle(labels) -> int:
    """The node's cycle number from a command's layout label `cycle=<n>`
    (-1 if absent)."""
    for lab in labels:
        if lab.startswith("cycle="):
            try:
                return int(lab[6:])
            except ValueError:
                return -1
    return -1


def decode_joint_state(b: bytes):
    """(stamp [s], names, positions) of a serialized sensor_msgs/JointState."""
    ma = _cdr_max_align(b)
    o = 4
    sec, nsec, slen = struct.unpack_from("<iII", b, o)
    o = _cdr_align(o + 12 + slen, 4, ma)
    (nn,) = struct.unpack_from("<I", b, o)
    o += 4
    names = []
    for _ in range(nn):
        (slen,) = struct.unpack_from("<I", b, o)
        names.append(b[o + 4:o + 3 + slen].decode())
        o = _cdr_align(o + 4 + slen, 4, ma)
    (npos,) = struct.unpack_from("<I", b, o)
    o = _cdr_align(o + 4, 8, ma)
    pos = np.frombuffer(b, "<f8", npos, o).copy()
    return sec + 1e-9 * nsec, names, pos


# ----------------------------------------------------------------- probe
@dataclass
class Diag:
    t: float
    name: str
    level: int
    message: str
    values: dict

    @property
    def state(self) -> str:
        """The state text ("tracking", "holding: stale target", ...): the
        status message, by the interface contract."""
        return self.message

    def f(self, key: str) -> float:
        """A KeyValue as float (NaN if absent or unparsable)."""
        try:
            return float(self.values[key])
        except (KeyError, ValueError):
            return math.nan


class Series:
    """A thread-safe append-only record of (t, value), trimmed to max_len."""

    def __init__(self, max_len: int):
        self._d = collections.deque(maxlen=max_len)
        self._lock = threading.Lock()
        self.count = 0

    def add(self, t, v):
        with self._lock:
            self._d.append((t, v))
            self.count += 1

    def since(self, t0: float, t1: float = math.inf):
        with self._lock:
            return [(t, v) for (t, v) in self._d if t0 <= t < t1]

    def last(self):
        with self._lock:
            return self._d[-1] if self._d else None

    def count_since(self, t0: float) -> int:
        with self._lock:
            n = 0
            for t, _ in reversed(self._d):
                if t < t0:
                    break
                n += 1
            return n


@dataclass
class Violation:
    t: float
    what: str
    q: list


class Probe:
    """The test's own ROS node. Create once per session."""

    def __init__(self, name="armangle_test_probe"):
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        n = self.node
        # Deep reader queues: the writers are keep-last-1, the queue on our
        # side absorbs Python's scheduling jitter so that counts are counts.
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        deep_be = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
        rel10 = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.commands = Series(120_000)
        # The node's cycle number of each command (same receive times).
        self.command_cycles = Series(120_000)
        self.joint_states = Series(120_000)
        # The same joint states keyed by their header stamp (the simulator's
        # publish time) mapped onto time.monotonic(): immune to the probe's
        # own processing delay, which is tracked in js_delay_max.
        self.js_stamped = Series(120_000)
        self.js_delay = Series(20_000)
        self._mono_minus_wall = time.monotonic() - time.time()
        self.diags: dict[str, Series] = collections.defaultdict(lambda: Series(2000))
        self.arm_angle = Series(20_000)
        self.manipulability = Series(20_000)
        self.profile = Series(2000)
        self.sim_violations = Series(2000)
        self.violations: list[Violation] = []
        self.bad_commands = 0
        self.cmd_len_errors = 0
        self._lim = kin.POS_LIMIT - kin.LIMIT_MARGIN + LIMIT_TOL
        # The 1 kHz streams live on a second node that no executor spins:
        # a thread takes their raw messages directly (see _poll_fast).
        self.fast_node = rclpy.create_node(name + "_fast")
        self._fast_subs = [
            (self.fast_node.create_subscription(Float64MultiArray, "/forward_position_controller/commands",
                                                lambda m: None, deep, raw=True), self._on_cmd_raw),
            (self.fast_node.create_subscription(JointState, "/joint_states", lambda m: None, deep_be, raw=True),
             self._on_js_raw),
        ]
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, rel10)
        n.create_subscription(Float64, "/armangle_node/arm_angle", lambda m: self.arm_angle.add(time.monotonic(), m.data), rel10)
        n.create_subscription(Float64, "/armangle_node/manipulability", lambda m: self.manipulability.add(time.monotonic(), m.data), rel10)
        n.create_subscription(Float64MultiArray, "/armangle_node/null_space_profile", lambda m: self.profile.add(time.monotonic(), np.array(m.data)), rel10)
        n.create_subscription(Float64, "/srs_sim/limit_violations", lambda m: self.sim_violations.add(time.monotonic(), m.data), rel10)
        self.target_pub = n.create_publisher(PoseStamped, "/target_pose", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._js_pub = None
        # target streaming
        self._target_lock = threading.Lock()
        self._target = None  # callable t -> (p, quat_xyzw, frame) | None
        self._stream_period = 0.01
        self._stop = threading.Event()
        self.targets_sent = 0
        # Targets are stamped this long before now (tests of stale stamps),
        # now being stamp_clock() [s] if set (simulated time), else the wall.
        self.stamp_age_s = 0.0
        self.stamp_clock = None
        self._spin_thread = threading.Thread(target=self._spin, name="probe-spin", daemon=True)
        self._stream_thread = threading.Thread(target=self._stream, name="probe-targets", daemon=True)
        self._fast_thread = threading.Thread(target=self._poll_fast, name="probe-fast", daemon=True)
        self._spin_thread.start()
        self._stream_thread.start()
        self._fast_thread.start()

    # ---------------------------------------------------------- callbacks
    def _spin(self):
        while not self._stop.is_set() and rclpy.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutting down
                if self._stop.is_set():
                    return
                raise

    def _poll_fast(self):
        while not self._stop.is_set():
            n = 0
            for sub, handler in self._fast_subs:
                while True:
                    try:
                        with sub.handle:
                            r = sub.handle.take_message(sub.msg_type, True)
                    except Exception:
                        if self._stop.is_set():
                            return
                        raise
                    if r is None:
                        break
                    handler(r[0])
                    n += 1
            if n == 0:
                time.sleep(0.002)

    def _on_cmd_raw(self, b):
        t = time.monotonic()
        labels = []
        q = decode_float64_multi_array(b, labels)
        self.command_cycles.add(t, command_cycle(labels))
        self._on_cmd_values(t, q)

    def _on_js_raw(self, b):
        t = time.monotonic()
        stamp, names, pos = decode_joint_state(b)
        if names == kin.JOINT_NAMES and len(pos) == 7:
            self.joint_states.add(t, pos)
            ts = stamp + self._mono_minus_wall
            self.js_stamped.add(ts, pos)
            if self.joint_states.count % 50 == 0:
                self.js_delay.add(t, t - ts)

    def _on_cmd_values(self, t, q):
        if q.shape != (7,):
            self.cmd_len_errors += 1
            self.violations.append(Violation(t, f"command has {q.size} values", q.tolist()))
            self.commands.add(t, q)
            return
        if not np.all(np.isfinite(q)):
            self.bad_commands += 1
            self.violations.append(Violation(t, "non-finite command", q.tolist()))
        elif np.any(np.abs(q) > self._lim):
            self.bad_commands += 1
            if len(self.violations) < 1000:
                self.violations.append(Violation(t, "command beyond the limits less margin", np.degrees(q).round(3).tolist()))
        self.commands.add(t, q)

    def probe_delay(self, t0=0.0) -> float:
        """Largest delay [s] between a joint state's stamp and its processing
        here since t0 (how far behind this probe is)."""
        d = [v for _, v in self.js_delay.since(t0)]
        return max(d) if d else math.nan

    def wait_quiet(self, series: "Series", quiet_s=0.5, timeout=10.0):
        """Wait until nothing has arrived on series for quiet_s (the probe has
        drained what was in flight)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            last = series.last()
            if last is None or time.monotonic() - last[0] > quiet_s:
                return
            time.sleep(0.05)
        raise AssertionError(f"still receiving after {timeout}s")

    def _on_diag(self, m):
        t = time.monotonic()
        for st in m.status:
            values = {kv.key: kv.value for kv in st.values}
            lvl = st.level if isinstance(st.level, int) else int.from_bytes(st.level, "little")
            self.diags[st.name].add(t, Diag(t, st.name, lvl, st.message, values))

    # ------------------------------------------------------------ targets
    def _stream(self):
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self._target_lock:
                fn = self._target
            if fn is not None:
                out = fn(time.monotonic())
                if out is not None:
                    self.publish_pose(*out)
            next_t += self._stream_period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def publish_pose(self, p, quat_xyzw, frame="world", stamp_ns=None):
        """A PoseStamped stamped now, or at stamp_ns [ns since the epoch]
        (0 = the zero stamp)."""
        msg = PoseStamped()
        msg.header.frame_id = frame
        if stamp_ns is None:
            now_ns = (self.node.get_clock().now().nanoseconds if self.stamp_clock is None
                      else int(self.stamp_clock() * 1e9))
            stamp_ns = now_ns - int(self.stamp_age_s * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in p)
        (msg.pose.orientation.x, msg.pose.orientation.y,
         msg.pose.orientation.z, msg.pose.orientation.w) = (float(v) for v in quat_xyzw)
        self.target_pub.publish(msg)
        self.targets_sent += 1

    def stream_target(self, fn, period=0.01):
        """Publish fn(t_monotonic) -> (p, quat_xyzw, frame[, stamp_ns]) every
        period; None stops."""
        with self._target_lock:
            self._target = fn
            self._stream_period = period

    def stream_static(self, p, quat_xyzw, frame="world", period=0.01):
        p = np.array(p, dtype=float)
        qv = np.array(quat_xyzw, dtype=float)
        self.stream_target(lambda t: (p, qv, frame), period)

    def stream_q(self, q, period=0.01):
        """Stream FK(q) as the target."""
        p, qv = kin.pose_msg_fields(q)
        self.stream_static(p, qv, "world", period)

    def stop_stream(self):
        self.stream_target(None)

    # ------------------------------------------------------- joint states
    def close_joint_state_publisher(self):
        """Drop the /joint_states publisher, so that no later node can take
        its last sample for the arm's state."""
        if self._js_pub is not None:
            self.node.destroy_publisher(self._js_pub)
            self._js_pub = None

    def publish_joint_state(self, names, positions):
        if self._js_pub is None:
            self._js_pub = self.node.create_publisher(JointState, "/joint_states", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        m = JointState()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.name = list(names)
        m.position = [float(v) for v in positions]
        self._js_pub.publish(m)

    # ------------------------------------------------------------ queries
    def last_diag(self, name=NODE_STATUS) -> Diag | None:
        last = self.diags[name].last()
        return last[1] if last else None

    def wait_diag(self, pred, timeout=10.0, name=NODE_STATUS, after=None) -> Diag:
        """The first diagnostics status (received after `after`, default now)
        that satisfies pred; AssertionError with the last one on timeout."""
        t0 = time.monotonic() if after is None else after
        deadline = time.monotonic() + timeout
        seen = None
        while time.monotonic() < deadline:
            for _, d in self.diags[name].since(t0):
                seen = d
                if pred(d):
                    return d
                t0 = d.t + 1e-9
            time.sleep(0.05)
        raise AssertionError(f"no {name} diagnostics matching within {timeout}s; last: "
                             f"{None if seen is None else (seen.message, seen.values)}")

    def wait_state(self, state: str, timeout=10.0, after=None) -> Diag:
        return self.wait_diag(lambda d: d.state == state, timeout, after=after)

    def next_diag(self, timeout=5.0, name=NODE_STATUS) -> Diag:
        return self.wait_diag(lambda d: True, timeout, name)

    def wait_joint_states(self, timeout=10.0, n=10):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if self.joint_states.count_since(t0) >= n:
                return self.joint_states.last()[1]
            time.sleep(0.02)
        raise AssertionError(f"no /joint_states within {timeout}s")

    def wait_commands(self, timeout=10.0, n=10):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if self.commands.count_since(t0) >= n:
                return self.commands.last()[1]
            time.sleep(0.02)
        raise AssertionError(f"no commands within {timeout}s")

    def current_q(self):
        last = self.joint_states.last()
        assert last is not None, "no joint state received yet"
        return last[1]

    def node_names(self):
        return set(self.node.get_node_names_and_namespaces())

    def topics(self) -> dict:
        return {name: types for name, types in self.node.get_topic_names_and_types()}

    def close(self):
        self._stop.set()
        self._stream_thread.join(2)
        self._spin_thread.join(2)
        self._fast_thread.join(2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.fast_node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def wait_until(pred, timeout, period=0.05, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(period)
    raise AssertionError(f"timed out after {timeout}s waiting for {what}")
