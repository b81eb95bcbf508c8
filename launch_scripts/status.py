#!/usr/bin/env python3
"""Live one-line status of a running armangle_node, for demo.sh.

Listens to /diagnostics (status "armangle_node", 1 Hz) and to
/forward_position_controller/commands (rate measured here), and prints

  12.0s  1000 Hz  λ  -31.2° → -30.0°  μ 0.1412 / best 0.1431 (98.7%)  tracking  sw 3  p99 21us

refreshed in place on a terminal (one line per report otherwise).
Run with the project's venv: .venv/bin/python launch_scripts/status.py
Options: --duration S (exit after S seconds), --plain (never redraw),
--namespace NS (the arm's namespace, e.g. /left).
"""

import argparse
import math
import signal
import sys
import time

from report_text import fixed, mu_share_percent


def fnum(values, key):
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return math.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=0.0, help="exit after this many seconds (0 = run until Ctrl-C)")
    ap.add_argument("--plain", action="store_true", help="print one line per report instead of redrawing")
    ap.add_argument("--namespace", default="/", help="the arm's ROS namespace, e.g. /left")
    args = ap.parse_args(argv)
    ns = args.namespace.strip("/")
    prefix = f"{ns}/" if ns else ""
    node_status, sim_status = f"{prefix}armangle_node", f"{prefix}srs_sim"
    # ROS only here: format_line() (and the tests of it) need none.
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    redraw = sys.stdout.isatty() and not args.plain
    # Stop cleanly on SIGINT and SIGTERM alike (demo.sh sends either).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)

    rclpy.init()
    node = rclpy.create_node("armangle_status")
    state = {"cmds": 0, "last_cmds": 0, "last_t": time.monotonic(), "rate": 0.0, "diag": None, "sim": None}

    def on_cmd(_msg):
        state["cmds"] += 1

    def on_diag(msg):
        for st in msg.status:
            if st.name == node_status:
                state["diag"] = {kv.key: kv.value for kv in st.values}
                state["diag"]["__message"] = st.message
            elif st.name == sim_status:
                state["sim"] = {kv.key: kv.value for kv in st.values}

    node.create_subscription(Float64MultiArray, f"/{prefix}forward_position_controller/commands", on_cmd,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE))

    t_start = time.monotonic()
    next_print = t_start + 1.0
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            now = time.monotonic()
            if now < next_print:
                continue
            next_print += 1.0
            dt = now - state["last_t"]
            state["rate"] = (state["cmds"] - state["last_cmds"]) / dt if dt > 0 else 0.0
            state["last_cmds"], state["last_t"] = state["cmds"], now
            print_line(now - t_start, state, redraw)
            if args.duration and now - t_start >= args.duration:
                break
    except KeyboardInterrupt:
        pass
    finally:
        if redraw:
            sys.stdout.write("\n")
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def format_line(t, state):
    """The status line for `state` (rate, last node and sim diagnostics) at t s."""
    d = state["diag"]
    if d is None:
        return f"{t:6.1f}s  {state['rate']:5.0f} Hz  (no diagnostics from armangle_node yet)"
    mu, best = fnum(d, "mu"), fnum(d, "mu_best_global")
    pct = mu_share_percent(mu, best)
    sim = state["sim"] or {}
    viol = sim.get("limit_violations", "?")
    lam, goal = fixed(fnum(d, "lambda_deg")), fixed(fnum(d, "lambda_goal_deg"))
    return (f"{t:6.1f}s  {state['rate']:5.0f} Hz  λ {lam:7.1f}° → {goal:7.1f}°  "
            f"μ {mu:.4f} / best {best:.4f} ({fixed(pct):5.1f}%)  {d.get('state', d.get('__message', '?'))}  "
            f"sw {d.get('switches', '?')}  p99 {d.get('cycle_compute_us_p99', '?')}us  sim violations {viol}")


def print_line(t, state, redraw):
    line = format_line(t, state)
    if redraw:
        sys.stdout.write("\r\x1b[2K" + line)
    else:
        sys.stdout.write(line + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
