#!/usr/bin/env bash
# Scripted, repeatable fault injection on armangle_node + srs_sim, in a
# private network namespace, with a PASS/FAIL verdict per scenario
# (launch_scripts/reliability.py). Every scenario also fails on any bad
# command (non-finite, beyond the limits less margin, a jump faster than the
# velocity limits) and on any srs_sim limit violation.
#
#   launch_scripts/faults.sh                 # every scenario
#   launch_scripts/faults.sh flood js_drop   # some
#   launch_scripts/faults.sh --ci            # the short subset run by test.sh
#   launch_scripts/faults.sh --list
#
# Scenarios: sim_restart, node_restart, js_drop, js_gaps, sim_stall,
# margin_start, candle, freeze, target_freeze, flood, cpu_hog,
# bad_joint_states, wrong_frame. Exit status: 0 = all PASS.
# Logs: out/test-logs/faults-*.log.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

[[ "${1:-}" == -h || "${1:-}" == --help ]] && { sed -n '2,16p' "$0"; exit 0; }
[[ "${ARMANGLE_SKIP_BUILD:-0}" == 1 ]] || build_release
ensure_venv
ros_env
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-44}" PYTHONDONTWRITEBYTECODE=1
mkdir -p out/test-logs
if in_private_netns; then
    exec "$ARMANGLE_PY" launch_scripts/reliability.py faults "$@"
fi
run_in_private_netns "$ARMANGLE_PY" launch_scripts/reliability.py faults "$@"
