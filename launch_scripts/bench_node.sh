#!/usr/bin/env bash
# Measures the node's figures (docs/BENCHMARKS.md): cycle compute time,
# period error, overruns (from the node's own histograms, via /diagnostics and
# its exit log), pose-in -> command-out latency seen from rclpy, and the
# node's CPU use at 1 kHz. Runs srs_sim + armangle_node in a private network
# namespace while it probes --steps target steps (default 150, about 30 s).
#
#   launch_scripts/bench_node.sh [--steps N] [--no-build] [--isolate-cpu] [--rt-tuned] [--node-arg ARG]...
#
# --node-arg passes one more --ros-args argument to the node, e.g.
# `--node-arg -p --node-arg cpu_dma_latency_us:=-1` for an A/B run.
# --isolate-cpu runs the usual real-time layout: the control thread pinned
# to the last CPU (cpu_affinity, which keeps the node's other threads off
# it), srs_sim and the probe on the other CPUs (taskset).
# --rt-tuned is --isolate-cpu plus a 50 us deadline spin with the cache
# warm-up step in it (deadline_spin_us:=50, cache_warm_up:=true): the
# layout and settings of the tuned figures in docs/BENCHMARKS.md.
#
# Before and after the node runs, `armangle rt-latency` measures the
# platform's baseline for the node's period error: the same real-time setup
# and CPU, waking every 1 ms with no work (20 s each, on the otherwise idle
# machine); the last line compares the two.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

steps=150
build=1
isolate=0
node_args=()
orig_args=("$@")
while [[ $# -gt 0 ]]; do
    case "$1" in
        --steps) steps="$2"; shift 2 ;;
        --no-build) build=0; shift ;;
        --isolate-cpu) isolate=1; shift ;;
        --rt-tuned) isolate=1; node_args+=(-p deadline_spin_us:=50 -p cache_warm_up:=true); shift ;;
        --node-arg) node_args+=("$2"); shift 2 ;;
        -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
        *) die "unknown option $1" ;;
    esac
done
if ! in_private_netns; then
    ((build)) && build_release
    ensure_venv
    fwd=()
    for a in ${node_args[@]+"${node_args[@]}"}; do fwd+=(--node-arg "$a"); done
    iso=()
    ((isolate)) && iso=(--isolate-cpu)
    run_in_private_netns "$0" --no-build --steps "$steps" ${iso[@]+"${iso[@]}"} ${fwd[@]+"${fwd[@]}"}
    exit $?
fi
ensure_venv
ros_env
logs="$ARMANGLE_ROOT/out/bench-logs"
mkdir -p "$logs"
install_cleanup_trap
others=()
if ((isolate)); then
    ncpu=$(nproc)
    ((ncpu >= 2)) || die "--isolate-cpu needs at least 2 CPUs"
    rt_cpu=$((ncpu - 1))
    others=(taskset -c "0-$((rt_cpu - 1))")
    node_args+=(-p "cpu_affinity:=$rt_cpu")
    log "control thread on CPU $rt_cpu; srs_sim and the probe on CPUs 0-$((rt_cpu - 1))"
fi
baseline=(--seconds 20 --json)
((isolate)) && baseline+=(--cpu "$rt_cpu")
log "platform baseline before the run: armangle rt-latency ${baseline[*]}"
"$ARMANGLE_BIN/armangle" rt-latency "${baseline[@]}" | tee "$logs/baseline_before.json" >&2
start_tracked srs_sim "$logs/srs_sim.log" ${others[@]+"${others[@]}"} "$ARMANGLE_BIN/srs_sim"
start_tracked armangle_node "$logs/armangle_node.log" "$ARMANGLE_BIN/armangle_node" \
    --ros-args --params-file "$ARMANGLE_ROOT/msg_config/armangle_node.params.yaml" \
    ${node_args[@]+"${node_args[@]}"}
sleep 2
${others[@]+"${others[@]}"} "$ARMANGLE_PY" "$ARMANGLE_ROOT/launch_scripts/bench_probe.py" --node-pid "$(tracked_pid armangle_node)" --steps "$steps" \
    | tee "$logs/probe.json"
cleanup_tracked
sleep 0.5
log "node exit summary:"
grep -E "control thread stopped|realtime|SCHED" "$logs/armangle_node.log" >&2 || true
log "platform baseline after the run: armangle rt-latency ${baseline[*]}"
"$ARMANGLE_BIN/armangle" rt-latency "${baseline[@]}" | tee "$logs/baseline_after.json" >&2
"$ARMANGLE_PY" - "$logs" <<'PY' >&2
import json, sys
d = sys.argv[1]
node = json.load(open(f"{d}/probe.json"))["diagnostics"] or {}
fl = [json.load(open(f"{d}/baseline_{w}.json")) for w in ("before", "after")]
p99 = float(node.get("period_error_us_p99", "nan"))
f99 = [f["period_error_us_p99"] for f in fl]
print(f"period error p99: node {p99:.0f} us; bare wake-up loop {f99[0]:.0f} us before, {f99[1]:.0f} us after "
      f"(node / worse baseline = {p99 / max(f99):.2f}); p99.9 node {node.get('period_error_us_p99_9')} us, baseline "
      f"{fl[0]['period_error_us_p99_9']:.0f} / {fl[1]['period_error_us_p99_9']:.0f} us; p50 node {node.get('period_error_us_p50')} us, "
      f"baseline {fl[0]['period_error_us_p50']:.0f} / {fl[1]['period_error_us_p50']:.0f} us")
PY
