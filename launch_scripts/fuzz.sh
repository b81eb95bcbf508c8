#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo-fuzz / libFuzzer) of the kinematics core,
# the controller, the ROS argument and params-file parsers and the config
# loaders; each target runs for a bounded time and its execution count is
# printed. The invariants live in tests/fuzz/harness/mod.rs (shared with the
# replay test tests/fuzz_regressions.rs, run by `cargo test`).
#
#   launch_scripts/fuzz.sh                         # every target, 60 s each
#   launch_scripts/fuzz.sh --seconds 600 kinematics config
#   launch_scripts/fuzz.sh --parallel 2            # two targets at a time
#   launch_scripts/fuzz.sh --runs 1000000 --seconds 3600 config  # stop at 1e6 runs
#   launch_scripts/fuzz.sh --no-sanitizer kinematics   # speed run, no ASan
#   launch_scripts/fuzz.sh --build-only            # just build (CI)
#
# Sanitizer: AddressSanitizer by default (cargo fuzz -s address): the
# kinematics core's AVX2 / AVX-512 kernels load and store through raw
# pointers, in bounds only by their callers' contracts, and ASan turns an
# access outside an allocation into a failure. A masked access past a
# slice's end but inside its allocation is invisible to ASan; the debug
# assertions (on here) check those contracts at each call site.
# --no-sanitizer builds without ASan (no shadow-memory checks: faster)
# for long speed runs; the summary says which build ran.
#
# Toolchain: the stable one with RUSTC_BOOTSTRAP=1 (libFuzzer and ASan need
# -Z flags), debug assertions and overflow checks on. Target dir
# ${CARGO_TARGET_DIR:-tests/fuzz/target}/fuzz-<sanitizer>, one per
# sanitizer so that switching does not rebuild. The working corpus is
# tests/fuzz/corpus/<target> (not committed), started from
# tests/fuzz/seeds/<target> and tests/fuzz/regressions/<target>. A crash is
# written to tests/fuzz/artifacts/<target>/: copy it to
# tests/fuzz/regressions/<target>/ once fixed. Exit status: 0 if no target
# found a failure.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

SECONDS_PER_TARGET=60
RUNS=-1
PARALLEL=1
BUILD_ONLY=0
SANITIZER=address
TARGETS=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --seconds) SECONDS_PER_TARGET="$2"; shift 2 ;;
        --parallel) PARALLEL="$2"; shift 2 ;;
        --runs) RUNS="$2"; shift 2 ;;
        --build-only) BUILD_ONLY=1; shift ;;
        --no-sanitizer) SANITIZER=none; shift ;;
        --sanitizer) SANITIZER="$2"; shift 2 ;;
        -h|--help) sed -n '2,35p' "$0"; exit 0 ;;
        -*) die "unknown option $1" ;;
        *) TARGETS+=("$1"); shift ;;
    esac
done
ALL_TARGETS=(kinematics controller ros_args params_file config)
[[ ${#TARGETS[@]} -gt 0 ]] || TARGETS=("${ALL_TARGETS[@]}")
for t in "${TARGETS[@]}"; do
    [[ " ${ALL_TARGETS[*]} " == *" $t "* ]] || die "unknown target $t (known: ${ALL_TARGETS[*]})"
done

case "$SANITIZER" in
    address | none) ;;
    *) die "unknown sanitizer $SANITIZER (address or none)" ;;
esac
FUZZ_DIR=tests/fuzz
TARGET_DIR="${CARGO_TARGET_DIR:-$ARMANGLE_ROOT/$FUZZ_DIR/target}/fuzz-$SANITIZER"
FUZZ_FLAGS=(--fuzz-dir "$FUZZ_DIR" -O -a -s "$SANITIZER" --codegen-units 4 --target-dir "$TARGET_DIR")
export RUSTC_BOOTSTRAP=1
# ASan: a leak is a failure too; a report ends the run and libFuzzer
# writes the input to the artifacts.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
if [[ "$SANITIZER" == address ]]; then
    SAN_NAME="AddressSanitizer"
else
    SAN_NAME="no sanitizer"
fi

if ! cargo fuzz --version >/dev/null 2>&1; then
    log "installing cargo-fuzz (crates.io)"
    cargo install --locked cargo-fuzz
fi

log "building fuzz targets (${SAN_NAME}, debug assertions): ${TARGETS[*]}"
for t in "${TARGETS[@]}"; do
    cargo fuzz build "${FUZZ_FLAGS[@]}" "$t"
done
BIN_DIR="$TARGET_DIR/x86_64-unknown-linux-gnu/release"
[[ "$BUILD_ONLY" == 1 ]] && { log "built (${SAN_NAME}): ${TARGETS[*]}"; exit 0; }

LOG_DIR="$ARMANGLE_ROOT/out/fuzz"
mkdir -p "$LOG_DIR"

run_target() {
    local t="$1" corpus="$FUZZ_DIR/corpus/$1" art="$FUZZ_DIR/artifacts/$1/"
    mkdir -p "$corpus" "$art"
    local extra=()
    for d in "$FUZZ_DIR/seeds/$t" "$FUZZ_DIR/regressions/$t"; do
        [[ -d "$d" ]] && extra+=("$d")
    done
    # -rss_limit_mb: a leak or a runaway allocation is a failure too.
    "$BIN_DIR/$t" "$corpus" ${extra[@]+"${extra[@]}"} \
        -max_total_time="$SECONDS_PER_TARGET" -runs="$RUNS" -print_final_stats=1 \
        -artifact_prefix="$art" -rss_limit_mb=2048 -timeout=10 -max_len=4096 \
        >"$LOG_DIR/$t.log" 2>&1
}

declare -A RC=()
declare -A PIDS=()
running=0
for t in "${TARGETS[@]}"; do
    log "fuzzing $t under ${SAN_NAME} for ${SECONDS_PER_TARGET}s (log out/fuzz/$t.log)"
    run_target "$t" &
    PIDS[$t]=$!
    running=$((running + 1))
    if ((running >= PARALLEL)); then
        wait -n || true
        running=$((running - 1))
    fi
done
for t in "${TARGETS[@]}"; do
    if wait "${PIDS[$t]}"; then RC[$t]=0; else RC[$t]=$?; fi
done

fail=0
printf '\nsanitizer: %s (cargo fuzz -s %s), debug assertions on\n' "$SAN_NAME" "$SANITIZER"
printf '%-12s %14s %10s %8s %s\n' target executions exec/s corpus result
for t in "${TARGETS[@]}"; do
    lf="$LOG_DIR/$t.log"
    execs="$(grep -o 'stat::number_of_executed_units: [0-9]*' "$lf" | awk '{print $2}' | tail -1)"
    [[ -n "$execs" ]] || execs="$(grep -o '#[0-9]*' "$lf" | tail -1 | tr -d '#')"
    rate="$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$lf" | awk '{print $2}' | tail -1)"
    ncorp="$(find "$FUZZ_DIR/corpus/$t" -type f | wc -l)"
    res=ok
    if grep -q -E '^(==[0-9]+== ?ERROR|.*panicked at)' "$lf"; then
        res="FAILED (see $lf and $FUZZ_DIR/artifacts/$t/)"
        fail=1
    elif grep -q 'libFuzzer: run interrupted' "$lf"; then
        res="interrupted, no finding"
        fail=1
    elif [[ "${RC[$t]}" != 0 ]]; then
        res="FAILED (rc ${RC[$t]}; see $lf and $FUZZ_DIR/artifacts/$t/)"
        fail=1
    fi
    printf '%-12s %14s %10s %8s %s\n' "$t" "${execs:-?}" "${rate:-?}" "$ncorp" "$res"
done
exit "$fail"
