#!/usr/bin/env bash
# The demo: build in release, start srs_sim (the simulated iiwa), armangle_node
# and the demo target publisher (`armangle demo-targets`), and print a live
# status line (command rate, λ, μ against the global best, state).
# Ctrl-C stops everything this script started (by PID).
#
#   launch_scripts/demo.sh                 # until Ctrl-C
#   launch_scripts/demo.sh --duration 30   # stop after 30 s
#   launch_scripts/demo.sh --isolated      # inside a private network namespace
#   launch_scripts/demo.sh -- -p hysteresis_ratio:=0.1   # extra node --ros-args
#   launch_scripts/demo.sh --namespace /left   # the whole arm in /left
#
# Options: --duration S, --no-build, --isolated (default when CI=true; needs
# root or user namespaces: no DDS traffic can leave the machine), --plain
# (one status line per second instead of redrawing), --namespace NS (the
# simulator, the node and the demo targets in NS, e.g. /left).
# Env: ROS_DOMAIN_ID (default 0); discovery is limited to this host
# (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Logs go to out/demo-logs/.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

duration=0
build=1
isolated=0
[[ "${CI:-}" == "true" ]] && isolated=1
plain=()
namespace=/
node_args=()
orig_args=("$@")
while [[ $# -gt 0 ]]; do
    case "$1" in
        --duration) duration="${2:?--duration needs seconds}"; shift 2 ;;
        --duration=*) duration="${1#*=}"; shift ;;
        --no-build) build=0; shift ;;
        --isolated) isolated=1; shift ;;
        --plain) plain=(--plain); shift ;;
        --namespace) namespace="${2:?--namespace needs a name}"; shift 2 ;;
        --namespace=*) namespace="${1#*=}"; shift ;;
        -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
        --) shift; node_args=("$@"); break ;;
        *) die "unknown option $1 (see --help)" ;;
    esac
done
[[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--duration wants seconds, got '$duration'"

if ((isolated)) && ! in_private_netns; then
    ((build)) && build_release
    ensure_venv
    log "re-running inside a private network namespace"
    run_in_private_netns "$0" --no-build "${orig_args[@]}"
    exit $?
fi

((build)) && build_release
for b in armangle_node srs_sim armangle; do
    [[ -x "$ARMANGLE_BIN/$b" ]] || die "missing $ARMANGLE_BIN/$b"
done
ensure_venv
ros_env
logs="$ARMANGLE_ROOT/out/demo-logs"
mkdir -p "$logs"
install_cleanup_trap

log "ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery LOCALHOST; logs in $logs"
ns_args=(-r "__ns:=$namespace")
start_tracked srs_sim "$logs/srs_sim.log" "$ARMANGLE_BIN/srs_sim" --ros-args "${ns_args[@]}"
start_tracked armangle_node "$logs/armangle_node.log" "$ARMANGLE_BIN/armangle_node" \
    --ros-args --params-file "$ARMANGLE_ROOT/msg_config/armangle_node.params.yaml" "${ns_args[@]}" \
    ${node_args[@]+"${node_args[@]}"}
start_tracked demo-targets "$logs/demo-targets.log" "$ARMANGLE_BIN/armangle" demo-targets --ros-args "${ns_args[@]}"
status_args=("${plain[@]+"${plain[@]}"}" --namespace "$namespace")
if [[ "$duration" != 0 ]]; then status_args+=(--duration "$duration"); fi
# The status printer in the foreground: it ends at --duration or on Ctrl-C.
# Meanwhile watch the others: if one dies, say so and stop.
env --default-signal=INT "$ARMANGLE_PY" "$ARMANGLE_ROOT/launch_scripts/status.py" ${status_args[@]+"${status_args[@]}"} &
status_pid=$!
ARMANGLE_PIDS+=("$status_pid")
ARMANGLE_PID_NAMES+=(status)
rc=0
targets_done=0
while pid_alive "$status_pid"; do
    for name in srs_sim armangle_node demo-targets; do
        pid="$(tracked_pid "$name")"
        [[ "$name" == demo-targets ]] && ((targets_done)) && continue
        if ! pid_alive "$pid"; then
            prc=0
            wait "$pid" 2>/dev/null || prc=$?
            if [[ "$name" == demo-targets && $prc == 0 ]]; then
                log "demo-targets finished its sequence"
                targets_done=1
                continue
            fi
            log "$name exited with status $prc; the end of its log:"
            tail -n 20 "$logs/$name.log" >&2 || true
            rc=1
            break 2
        fi
    done
    sleep 0.5
done
wait "$status_pid" 2>/dev/null || true
exit $rc
