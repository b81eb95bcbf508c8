#!/usr/bin/env bash
# Soak test: armangle_node + srs_sim + a random target generator for N
# minutes in a private network namespace (DDS stays on this host). The
# generator (launch_scripts/reliability.py) streams smooth random
# trajectories, jumps, unreachable poses, pauses, bad messages (NaN/inf,
# zero and non-unit quaternions, wrong frames) and corrupts 1 % of all
# messages at the byte level. At the end it prints commands sent, srs_sim's
# limit violations (must be 0), NaN commands (0), the period-error/overrun
# figures from the node's /diagnostics, node RSS at start/after warm-up/end
# (growth <= 1 MiB after warm-up) and the final state.
#
#   launch_scripts/soak.sh --minutes 30 [--seed 7] [--node-arg '-p' --node-arg 'lock_memory:=false']
#
# Exit status: 0 = PASS. Logs: out/test-logs/soak-*.log.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

MINUTES=10
EXTRA=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --minutes) MINUTES="$2"; shift 2 ;;
        --seed) EXTRA+=(--seed "$2"); shift 2 ;;
        --node-arg) EXTRA+=("--node-arg=$2"); shift 2 ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) die "unknown argument $1" ;;
    esac
done

[[ "${ARMANGLE_SKIP_BUILD:-0}" == 1 ]] || build_release
ensure_venv
ros_env
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-43}" PYTHONDONTWRITEBYTECODE=1
mkdir -p out/test-logs
log "soak for ${MINUTES} min (private network namespace)"
if in_private_netns; then
    exec "$ARMANGLE_PY" launch_scripts/reliability.py soak --minutes "$MINUTES" ${EXTRA[@]+"${EXTRA[@]}"}
fi
run_in_private_netns "$ARMANGLE_PY" launch_scripts/reliability.py soak --minutes "$MINUTES" ${EXTRA[@]+"${EXTRA[@]}"}
