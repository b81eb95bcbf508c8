#!/usr/bin/env bash
# The kinematics tests under AddressSanitizer: the library's kinematics unit
# tests, the property tests, the fuzz regression replay and the other
# kinematics integration tests, built with -Zsanitizer=address and debug
# assertions (the test profile: opt-level 2, debug assertions on), without
# the ROS feature (the kinematics core does not need it).
#
#   launch_scripts/asan.sh                  # every test below
#   launch_scripts/asan.sh --test batch     # extra args go to cargo test
#
# The tests take the CPU's own kernels, chosen at run time: on a CPU with
# AVX2 + FMA and no AVX-512 those are the AVX2 ones (sweep, μ² tables,
# peak scan, batch chunks, admissible set, projection), and the unit tests
# that compare every lane width with the portable code run the AVX2 and the
# portable kernels side by side. ASan turns a load or store outside an
# allocation into a failure; the debug assertions at each lane load or
# store check that it stays inside its slice (which ASan cannot see when
# the slice ends before its allocation does).
#
# Too slow for every CI run (see docs/RELIABILITY.md for its duration);
# not part of launch_scripts/test.sh. Toolchain: the stable one with
# RUSTC_BOOTSTRAP=1. Target dir ${CARGO_TARGET_DIR:-target}/asan.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

HOST="$(rustc -vV | awk '/^host:/ {print $2}')"
TARGET_DIR="${CARGO_TARGET_DIR:-$ARMANGLE_ROOT/target}/asan"
export RUSTC_BOOTSTRAP=1
# --target: only the code of the target gets the sanitizer, not the build
# scripts and proc macros. The standard library is the shipped one (not
# instrumented): what is checked is the crate's own code and its
# dependencies.
export CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUSTFLAGS="-Zsanitizer=address ${ASAN_EXTRA_RUSTFLAGS:-}"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:detect_stack_use_after_return=1}"

TESTS=(
    --lib
    --test kinematics_props
    --test fuzz_regressions
    --test admissible_sweep
    --test batch
    --test degenerate
    --test stress_kinematics
    --test paper_best_configuration
)
[[ $# -gt 0 ]] && TESTS=("$@")

if grep -q -w avx512f /proc/cpuinfo; then
    kernels="AVX-512 (and AVX2 where no AVX-512 kernel exists)"
elif grep -q -w avx2 /proc/cpuinfo && grep -q -w fma /proc/cpuinfo; then
    kernels="AVX2 + FMA"
else
    kernels="portable only"
fi
log "AddressSanitizer, target $HOST, kernels of this CPU: $kernels"
t0=$SECONDS
cargo test --target "$HOST" --target-dir "$TARGET_DIR" --no-default-features \
    "${TESTS[@]}"
log "ASan tests passed in $((SECONDS - t0)) s (build included)"
