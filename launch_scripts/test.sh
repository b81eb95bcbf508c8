#!/usr/bin/env bash
# THE test command: checks formatting and lints (clippy, with and without
# the ROS feature), builds, runs every Rust test (and, without the ROS
# feature, the unit and allocation tests), keeps the benches compiling, installs the Python test
# environment if needed and runs the rclpy black-box tests of the real
# binaries inside a private network namespace (DDS never leaves the host).
#
#   launch_scripts/test.sh                 # everything
#   launch_scripts/test.sh -- -k tracking  # extra args go to pytest
#
#   launch_scripts/test.sh -- tests/python/test_graph.py -x
#
# Environment: ROS_DOMAIN_ID (default 42 inside the private namespace),
# ARMANGLE_SKIP_RUST=1 to go straight to the Python tests (local use only;
# ignored when CI=true), PYTEST_TIMEOUT_S (default 1500).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

PYTEST_ARGS=()
if [[ "${1:-}" == "--" ]]; then
    shift
    PYTEST_ARGS=("$@")
fi

T0=$SECONDS
declare -a SUMMARY=()
step() {
    local name="$1"
    shift
    local t=$SECONDS
    log "=== $name"
    "$@"
    SUMMARY+=("$(printf '%-45s %4ds' "$name" $((SECONDS - t)))")
}

# The linters first: a formatting or lint error fails in a minute, before
# the long builds and tests.
ensure_lint_tools() {
    if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
        command -v rustup >/dev/null || die "cargo fmt / cargo clippy missing and no rustup to install them"
        rustup component add clippy rustfmt
    fi
}

# The kinematics and control core must not pull in the CLI's or the
# analysis' dependencies.
check_core_dependencies() {
    local found
    found=$(cargo tree --no-default-features -e normal --prefix none | grep -E '^(clap|plotters|rayon) ' || true)
    [[ -z "$found" ]] || die "the core (--no-default-features) depends on: $found"
}

if [[ "${CI:-}" == "true" || "${ARMANGLE_SKIP_RUST:-0}" != "1" ]]; then
    step "lint tools (clippy, rustfmt)" ensure_lint_tools
    step "OpenSSL headers (libssl-dev, pkg-config)" ensure_openssl_dev
    step "cargo fmt --check" cargo fmt --check
    step "cargo clippy --all-targets -- -D warnings" \
        cargo clippy --all-targets -- -D warnings
    step "cargo clippy --no-default-features --all-targets -- -D warnings" \
        cargo clippy --no-default-features --all-targets -- -D warnings
    step "core dependencies (no clap, plotters, rayon)" check_core_dependencies
    # One profile (release) for everything: the binaries, the tests and the
    # benches then share one set of compiled dependencies.
    step "cargo build --release --bins" cargo build --release --bins
    step "cargo test --release" cargo test --release
    # Without the features: every target is linted above; the unit tests
    # and the allocation test run here (the other test binaries exercise
    # the same core code, already run above).
    step "cargo test --release --no-default-features --lib --test alloc_free" \
        cargo test --release --no-default-features --lib --test alloc_free
    step "cargo bench --no-run" cargo bench --no-run
else
    log "ARMANGLE_SKIP_RUST=1: skipping the Rust steps (binaries must be built)"
fi

for b in armangle_node srs_sim armangle; do
    [[ -x "$ARMANGLE_BIN/$b" ]] || die "missing $ARMANGLE_BIN/$b (cargo build --release --bins)"
done

step "python venv (.venv)" ensure_venv

mkdir -p "$ARMANGLE_ROOT/out/test-logs"
run_pytest() {
    # Inside the private namespace: loopback only, so DDS stays on the host.
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
    export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
    export PYTHONDONTWRITEBYTECODE=1
    # Our own timeout so that a hung DDS test can never hang CI.
    # Default: the whole suite; a first argument naming tests replaces it.
    local where=(tests/python)
    if [[ "${1:-}" == tests/* ]]; then where=(); fi
    timeout --signal=INT --kill-after=30 "${PYTEST_TIMEOUT_S:-1500}" \
        "$ARMANGLE_PY" -m pytest ${where[@]+"${where[@]}"} -ra --durations=15 \
        -p no:cacheprovider --junitxml=out/test-logs/pytest.xml "$@"
}
export -f run_pytest log die
export ARMANGLE_PY ARMANGLE_ROOT
if in_private_netns; then
    step "pytest (rclpy black-box)" run_pytest ${PYTEST_ARGS[@]+"${PYTEST_ARGS[@]}"}
else
    step "pytest (rclpy black-box, private netns)" \
        run_in_private_netns bash -c 'set -euo pipefail; cd "$ARMANGLE_ROOT"; run_pytest "$@"' run-pytest \
        ${PYTEST_ARGS[@]+"${PYTEST_ARGS[@]}"}
fi

# Fault injection, the short subset not covered by tests/python (flood,
# 500 ms joint-state drop, frozen target publisher, bad joint states); its
# own private namespace. The fuzz regression seeds are replayed by
# `cargo test` (tests/fuzz_regressions.rs); the long runs are
# launch_scripts/{fuzz,soak,faults}.sh.
step "fault injection (faults.sh --ci)" env ARMANGLE_SKIP_BUILD=1 launch_scripts/faults.sh --ci

log "=== all tests passed in $((SECONDS - T0))s"
for s in "${SUMMARY[@]}"; do log "    $s"; done
