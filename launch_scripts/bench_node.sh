#!/usr/bin/env bash
# Measures the node's figures (README "Measured figures"): cycle compute time,
# period error, overruns (from the node's own histograms, via /diagnostics and
# its exit log), pose-in -> command-out latency seen from rclpy, and the
# node's CPU use at 1 kHz. Runs srs_sim + armangle_node in a private network
# namespace for --duration seconds of latency probing (default 60).
#
#   launch_scripts/bench_node.sh [--duration S] [--no-build]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

steps=150
build=1
orig_args=("$@")
while [[ $# -gt 0 ]]; do
    case "$1" in
        --steps) steps="$2"; shift 2 ;;
        --no-build) build=0; shift ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        *) die "unknown option $1" ;;
    esac
done
if ! in_private_netns; then
    ((build)) && build_release
    ensure_venv
    run_in_private_netns "$0" --no-build --steps "$steps"
    exit $?
fi
ensure_venv
ros_env
logs="$ARMANGLE_ROOT/out/bench-logs"
mkdir -p "$logs"
install_cleanup_trap
start_tracked srs_sim "$logs/srs_sim.log" "$ARMANGLE_BIN/srs_sim"
start_tracked armangle_node "$logs/armangle_node.log" "$ARMANGLE_BIN/armangle_node" \
    --ros-args --params-file "$ARMANGLE_ROOT/msg_config/armangle_node.params.yaml"
sleep 2
"$ARMANGLE_PY" "$ARMANGLE_ROOT/launch_scripts/bench_probe.py" --node-pid "$(tracked_pid armangle_node)" --steps "$steps" \
    | tee "$logs/probe.json"
cleanup_tracked
sleep 0.5
log "node exit summary:"
grep -E "control thread stopped|realtime|SCHED" "$logs/armangle_node.log" >&2 || true
