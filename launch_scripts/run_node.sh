#!/usr/bin/env bash
# Start armangle_node alone (release build), in the foreground.
#   launch_scripts/run_node.sh [--no-build] [node args...]
#   launch_scripts/run_node.sh --ros-args -p hysteresis_ratio:=0.1 -r __ns:=/left
# Without --params-file, msg_config/armangle_node.params.yaml is used.
# Env: ROS_DOMAIN_ID (default 0); discovery stays on localhost.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
build=1
if [[ "${1:-}" == "--no-build" ]]; then build=0; shift; fi
((build)) && build_release
ros_env
args=("$@")
if [[ " ${args[*]-} " != *" --params-file "* ]]; then
    if [[ " ${args[*]-} " == *" --ros-args "* ]]; then
        args+=(--params-file "$ARMANGLE_ROOT/msg_config/armangle_node.params.yaml")
    else
        args+=(--ros-args --params-file "$ARMANGLE_ROOT/msg_config/armangle_node.params.yaml")
    fi
fi
log "ROS_DOMAIN_ID=$ROS_DOMAIN_ID: armangle_node ${args[*]}"
exec "$ARMANGLE_BIN/armangle_node" "${args[@]}"
