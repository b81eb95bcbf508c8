#!/usr/bin/env python3
"""Measures a running armangle_node from outside, for bench_node.sh.

- pose-in -> command-out latency: with the arm settled, publish a target
  1 mm away and time the first command on /forward_position_controller/commands
  that differs from the settled one, both ends in this process. Two clocks
  for the command's arrival: its reception stamp in rclpy's MessageInfo
  (set by the DDS layer when the sample arrived, the figure reported as
  latency_ms_*) and the time this Python callback ran (callback_latency_ms_*,
  which adds this process's own queueing behind the other 999 commands a
  second it receives);
- the node's CPU use: utime + stime of its PID over the run (/proc);
- the time the hypervisor took from this machine's CPUs over the run
  (steal, /proc/stat): on a VM, time a vCPU was not running although the
  guest wanted it to, which a guest thread sees as an unexplained stall
  and even counts as its own CPU time;
- the node's own cycle figures from /diagnostics (compute time, period error,
  overruns) at the end of the run.
Prints one JSON object on stdout.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "python"))
import kin  # noqa: E402  (the tests' independent numpy kinematics)


def cpu_ticks(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15)


def steal_ticks():
    """Steal time of all CPUs together (the 8th value of /proc/stat's cpu line)."""
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("cpu "):
                return int(line.split()[8])
    return 0


def thread_ticks(pid):
    """utime + stime per thread name (threads of the same name summed)."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                head, tail = f.read().rsplit(")", 1)
            name = head.split("(", 1)[1]
            fields = tail.split()
            out[name] = out.get(name, 0) + int(fields[11]) + int(fields[12])
        except (OSError, IndexError, ValueError):
            pass  # the thread ended meanwhile
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node-pid", type=int, required=True)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--settle-s", type=float, default=0.3)
    ap.add_argument("--frame", default="world")
    args = ap.parse_args()

    rclpy.init()
    node = rclpy.create_node("armangle_bench_probe")
    state = {"cmd": None, "cmd_t": None, "q": None, "diag": None}
    changes = []

    def on_cmd(msg, info):
        now = time.monotonic()
        v = np.array(msg.data)
        prev = state["cmd"]
        if prev is not None and np.max(np.abs(v - prev)) > 1e-9:
            # (callback time, DDS reception time [ns, system clock; 0 if the
            # middleware does not stamp])
            changes.append((now, info.get("received_timestamp", 0)))
        state["cmd"] = v
        state["cmd_t"] = now

    def on_js(msg):
        state["q"] = np.array(msg.position[:7])

    def on_diag(msg):
        for s in msg.status:
            if s.name == "armangle_node":
                state["diag"] = {kv.key: kv.value for kv in s.values}

    be = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Float64MultiArray, "/forward_position_controller/commands", on_cmd, be)
    js_sub = node.create_subscription(JointState, "/joint_states", on_js, be)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub = node.create_publisher(PoseStamped, "/target_pose", 10)

    def spin_for(s):
        end = time.monotonic() + s
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.001)

    t_end = time.monotonic() + 20
    while (state["q"] is None or state["cmd"] is None) and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if state["q"] is None or state["cmd"] is None:
        print(json.dumps({"error": "no joint states or commands"}))
        return 1
    # Only the start pose is needed: 1000 joint states a second more for
    # this Python process would queue ahead of the commands it times.
    node.destroy_subscription(js_sub)
    r0, p0 = kin.fk(state["q"])
    quat = kin.quat_from_matrix(r0)  # x, y, z, w

    def target(dx):
        m = PoseStamped()
        m.header.frame_id = args.frame
        m.header.stamp = node.get_clock().now().to_msg()
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(p0[0] + dx), float(p0[1]), float(p0[2])
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (float(v) for v in quat)
        return m

    def settle(dx, max_s):
        """Publish the target at dx until no command changed for 150 ms."""
        end = time.monotonic() + max_s
        while time.monotonic() < end:
            pub.publish(target(dx))
            spin_for(0.05)
            if not changes or time.monotonic() - changes[-1][0] > 0.15:
                return True
        return False

    settle(0.0, 30.0)  # first acquisition: the elbow may swing to its peak
    ticks0, wall0 = cpu_ticks(args.node_pid), time.monotonic()
    steal0 = steal_ticks()
    threads0 = thread_ticks(args.node_pid)
    lat = []
    lat_rx = []
    skipped = 0
    for i in range(args.steps):
        here, there = (0.0, 0.001) if i % 2 == 0 else (0.001, 0.0)
        if not settle(here, 3.0):
            skipped += 1
            continue
        n0 = len(changes)
        m = target(there)
        t0, t0_ns = time.monotonic(), time.time_ns()
        pub.publish(m)
        while len(changes) == n0 and time.monotonic() < t0 + 0.1:
            rclpy.spin_once(node, timeout_sec=0.0005)
        if len(changes) > n0:
            cb_t, rx_ns = changes[n0]
            lat.append(cb_t - t0)
            if rx_ns > 0:
                lat_rx.append((rx_ns - t0_ns) * 1e-9)
        else:
            skipped += 1
    ticks1, wall1 = cpu_ticks(args.node_pid), time.monotonic()
    steal1 = steal_ticks()
    threads1 = thread_ticks(args.node_pid)
    spin_for(1.5)
    hz = os.sysconf("SC_CLK_TCK")
    def pct(xs, q):
        return float(np.percentile(np.array(xs) * 1e3, q)) if len(xs) else math.nan

    out = {
        "latency_samples": len(lat_rx),
        "latency_skipped": skipped,
        "latency_ms_p50": pct(lat_rx, 50),
        "latency_ms_p99": pct(lat_rx, 99),
        "latency_ms_max": pct(lat_rx, 100),
        "callback_latency_ms_p50": pct(lat, 50),
        "callback_latency_ms_p99": pct(lat, 99),
        "callback_latency_ms_max": pct(lat, 100),
        "node_cpu_percent_of_one_core": 100.0 * (ticks1 - ticks0) / hz / (wall1 - wall0),
        "window_s": wall1 - wall0,
        "host_steal_ms": 1e3 * (steal1 - steal0) / hz,
        "host_steal_percent_of_one_cpu": 100.0 * (steal1 - steal0) / hz / (wall1 - wall0),
        # where the CPU goes, per thread name (percent of one core)
        "node_cpu_percent_by_thread": {
            k: round(100.0 * (v - threads0.get(k, 0)) / hz / (wall1 - wall0), 2)
            for k, v in sorted(threads1.items(), key=lambda kv: -(kv[1] - threads0.get(kv[0], 0)))
            if v - threads0.get(k, 0) > 0
        },
        "diagnostics": state["diag"],
    }
    print(json.dumps(out, indent=1))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
