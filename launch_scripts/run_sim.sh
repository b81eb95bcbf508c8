#!/usr/bin/env bash
# Start srs_sim (the 1 kHz joint-position simulator) alone, in the foreground.
#   launch_scripts/run_sim.sh [--no-build] [sim args...]
#   launch_scripts/run_sim.sh --ros-args -p latency_ms:=5.0 -p noise_rad:=0.0001
# Env: ROS_DOMAIN_ID (default 0); discovery stays on localhost.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
build=1
if [[ "${1:-}" == "--no-build" ]]; then build=0; shift; fi
((build)) && build_release
ros_env
log "ROS_DOMAIN_ID=$ROS_DOMAIN_ID: srs_sim $*"
exec "$ARMANGLE_BIN/srs_sim" "$@"
