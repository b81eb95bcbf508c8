# shellcheck shell=bash
# Shared helpers for the launch scripts: repo paths, the ROS environment,
# the Python venv, PID tracking and cleanup, and the private network
# namespace. Source it; it sets no shell options of its own.

ARMANGLE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ARMANGLE_BIN="${ARMANGLE_ROOT}/target/release"
ARMANGLE_VENV="${ARMANGLE_VENV:-${ARMANGLE_ROOT}/.venv}"
ARMANGLE_PY="${ARMANGLE_VENV}/bin/python"

# The Python packages of the rclpy black-box tests and the status printer.
# This exact set installs on Python 3.11 from PyPI (rclpy with Fast DDS).
ARMANGLE_PY_PACKAGES=(
    "ros-jazzy-rclpy[fastrtps]" ros-jazzy-geometry-msgs ros-jazzy-sensor-msgs
    ros-jazzy-std-msgs ros-jazzy-trajectory-msgs ros-jazzy-diagnostic-msgs
    ros-jazzy-visualization-msgs ros-jazzy-std-srvs ros-jazzy-nav-msgs ruckig pytest numpy
)

log() { printf '[%s] %s\n' "$(date -u +%H:%M:%S)" "$*" >&2; }
die() { log "ERROR: $*"; exit 1; }

# ROS 2 environment for every process we start: discovery stays on this
# host, and a domain id (0 unless the caller set one).
ros_env() {
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-0}"
    export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
    export RUST_LOG="${RUST_LOG:-info,rustdds=error,ros2_client=warn}"
}

# The `security` feature (a default one) links the system OpenSSL: its
# headers and pkg-config entry must be there before any cargo build. On a
# fresh machine (CI runs as root) they are installed with apt-get.
ensure_openssl_dev() {
    pkg-config --exists openssl 2>/dev/null && return 0
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
        log "installing libssl-dev pkg-config (OpenSSL, for the security feature)"
        DEBIAN_FRONTEND=noninteractive apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libssl-dev pkg-config >/dev/null
    fi
    pkg-config --exists openssl 2>/dev/null \
        || die "OpenSSL development files missing: apt-get install libssl-dev pkg-config (or build without SROS2: --no-default-features --features ros,cli)"
}

# Build every binary in release (all default features, i.e. with ROS).
build_release() {
    ensure_openssl_dev
    log "cargo build --release --bins"
    (cd "$ARMANGLE_ROOT" && cargo build --release --bins)
}

# Create the venv if missing and install the packages if any is missing.
# Fast when everything is already there: one import check, no pip call.
ensure_venv() {
    local py="${PYTHON:-python3.11}"
    if [[ ! -x "$ARMANGLE_PY" ]]; then
        command -v "$py" >/dev/null || die "$py not found (the venv needs Python 3.11)"
        log "creating venv $ARMANGLE_VENV"
        "$py" -m venv "$ARMANGLE_VENV"
    fi
    if "$ARMANGLE_PY" - <<'EOF' 2>/dev/null
import rclpy, numpy, ruckig, pytest  # noqa: F401
from geometry_msgs.msg import PoseStamped  # noqa: F401
from sensor_msgs.msg import JointState  # noqa: F401
from std_msgs.msg import Float64MultiArray  # noqa: F401
from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401
from trajectory_msgs.msg import JointTrajectory  # noqa: F401
from visualization_msgs.msg import Marker  # noqa: F401
from nav_msgs.msg import Path  # noqa: F401
from std_srvs.srv import Trigger  # noqa: F401
from rcl_interfaces.srv import SetParameters  # noqa: F401
EOF
    then
        return 0
    fi
    log "installing Python packages into $ARMANGLE_VENV"
    "$ARMANGLE_PY" -m pip install --disable-pip-version-check -q "${ARMANGLE_PY_PACKAGES[@]}"
    "$ARMANGLE_PY" -c 'import rclpy, numpy, ruckig, pytest' || die "the venv is still incomplete after pip install"
}

# ------------------------------------------------------------ PID tracking
# Every process a script starts is recorded here and only these are ended.
ARMANGLE_PIDS=()
ARMANGLE_PID_NAMES=()

# start_tracked NAME LOGFILE CMD... : start CMD in the background in its own
# session (so a Ctrl-C in the terminal reaches it only through us), record
# its PID, and print it. Background jobs of a script start with SIGINT
# ignored; `env --default-signal` gives CMD a normal SIGINT again, so that
# it can shut down cleanly on the SIGINT that stop_pid sends first.
start_tracked() {
    local name="$1" logfile="$2"
    shift 2
    if [[ -n "$logfile" ]]; then
        setsid env --default-signal=INT "$@" >"$logfile" 2>&1 </dev/null &
    else
        setsid env --default-signal=INT "$@" </dev/null &
    fi
    local pid=$!
    ARMANGLE_PIDS+=("$pid")
    ARMANGLE_PID_NAMES+=("$name")
    log "started $name (pid $pid)${logfile:+, log $logfile}"
}

# The PID of the last process started as NAME, or nothing.
tracked_pid() {
    local i
    for ((i = ${#ARMANGLE_PIDS[@]} - 1; i >= 0; i--)); do
        if [[ "${ARMANGLE_PID_NAMES[$i]}" == "$1" ]]; then
            echo "${ARMANGLE_PIDS[$i]}"
            return 0
        fi
    done
    return 1
}

pid_alive() { kill -0 "$1" 2>/dev/null; }

# stop_pid PID [GRACE_S]: SIGINT, then SIGTERM, then SIGKILL, by PID only.
# The process was started with setsid, so its PID is also its process group:
# the signals go to that group (the process and any children it made).
stop_pid() {
    local pid="$1" grace="${2:-5}" sig t
    pid_alive "$pid" || { wait "$pid" 2>/dev/null || true; return 0; }
    for sig in INT TERM KILL; do
        kill -s "$sig" -- "-$pid" 2>/dev/null || kill -s "$sig" "$pid" 2>/dev/null || true
        for ((t = 0; t < grace * 10; t++)); do
            pid_alive "$pid" || break 2
            sleep 0.1
        done
    done
    wait "$pid" 2>/dev/null || true
}

# Stop everything we started, newest first.
cleanup_tracked() {
    local i
    for ((i = ${#ARMANGLE_PIDS[@]} - 1; i >= 0; i--)); do
        local pid="${ARMANGLE_PIDS[$i]}"
        if pid_alive "$pid"; then
            log "stopping ${ARMANGLE_PID_NAMES[$i]} (pid $pid)"
            stop_pid "$pid" 3
        fi
    done
    ARMANGLE_PIDS=()
    ARMANGLE_PID_NAMES=()
}

# Install the cleanup on exit and on Ctrl-C / TERM (the exit status is kept).
install_cleanup_trap() {
    trap 'rc=$?; trap - EXIT; cleanup_tracked; exit $rc' EXIT
    trap 'exit 130' INT
    trap 'exit 143' TERM
}

# ------------------------------------------------------ network namespace
# Inside a fresh network namespace: bring up loopback and route multicast
# over it (RustDDS discovers by multicast); there is no other interface, so
# no DDS packet can leave the machine.
netns_setup_lo() {
    ip link set lo up
    ip link set lo multicast on 2>/dev/null || true
    ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
}

# True if we already run in a private network namespace that only has lo.
# (sysfs still shows the host's interfaces inside unshare -n: ask ip.)
in_private_netns() {
    local ifs
    ifs="$(ip -o link show 2>/dev/null | awk -F': ' '{print $2}' | tr '\n' ' ')"
    [[ "$ifs" == "lo " ]]
}

# Run a command in a new private network namespace (needs root or
# unprivileged user namespaces).
run_in_private_netns() {
    local setup
    setup="$(declare -f netns_setup_lo)"
    unshare -n bash -c "${setup}"$'\n''netns_setup_lo; exec "$@"' armangle-netns "$@"
}
