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
#   launch_scripts/fuzz.sh --runs 10000000 --seconds 3600 config  # stop at 1e7 runs
#   launch_scripts/fuzz.sh --build-only            # just build (CI)
#
# Toolchain: the stable one with RUSTC_BOOTSTRAP=1 (libFuzzer needs -Z
# flags); no sanitizer (the code under test is safe Rust; ASan would cost
# ~2x), debug assertions and overflow checks on. Own target dir
# tests/fuzz/target. The working corpus is tests/fuzz/corpus/<target>
# (not committed), started from tests/fuzz/seeds/<target> and
# tests/fuzz/regressions/<target>. A crash is written to
# tests/fuzz/artifacts/<target>/: copy it to tests/fuzz/regressions/<target>/
# once fixed. Exit status: 0 if no target found a failure.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
cd "$ARMANGLE_ROOT"

SECONDS_PER_TARGET=60
RUNS=-1
PARALLEL=1
BUILD_ONLY=0
TARGETS=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --seconds) SECONDS_PER_TARGET="$2"; shift 2 ;;
        --parallel) PARALLEL="$2"; shift 2 ;;
        --runs) RUNS="$2"; shift 2 ;;
        --build-only) BUILD_ONLY=1; shift ;;
        -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
        -*) die "unknown option $1" ;;
        *) TARGETS+=("$1"); shift ;;
    esac
done
ALL_TARGETS=(kinematics controller ros_args params_file config)
[[ ${#TARGETS[@]} -gt 0 ]] || TARGETS=("${ALL_TARGETS[@]}")
for t in "${TARGETS[@]}"; do
    [[ " ${ALL_TARGETS[*]} " == *" $t "* ]] || die "unknown target $t (known: ${ALL_TARGETS[*]})"
done

FUZZ_DIR=tests/fuzz
FUZZ_FLAGS=(--fuzz-dir "$FUZZ_DIR" -O -a -s none --codegen-units 4)
export RUSTC_BOOTSTRAP=1

if ! cargo fuzz --version >/dev/null 2>&1; then
    log "installing cargo-fuzz (crates.io)"
    cargo install --locked cargo-fuzz
fi

log "building fuzz targets: ${TARGETS[*]}"
for t in "${TARGETS[@]}"; do
    cargo fuzz build "${FUZZ_FLAGS[@]}" "$t"
done
BIN_DIR="$FUZZ_DIR/target/x86_64-unknown-linux-gnu/release"
[[ "$BUILD_ONLY" == 1 ]] && { log "built: ${TARGETS[*]}"; exit 0; }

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
    log "fuzzing $t for ${SECONDS_PER_TARGET}s (log out/fuzz/$t.log)"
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
printf '\n%-12s %14s %10s %8s %s\n' target executions exec/s corpus result
for t in "${TARGETS[@]}"; do
    lf="$LOG_DIR/$t.log"
    execs="$(grep -o 'stat::number_of_executed_units: [0-9]*' "$lf" | awk '{print $2}' | tail -1)"
    [[ -n "$execs" ]] || execs="$(grep -o '#[0-9]*' "$lf" | tail -1 | tr -d '#')"
    rate="$(grep -o 'stat::average_exec_per_sec: [0-9]*' "$lf" | awk '{print $2}' | tail -1)"
    ncorp="$(find "$FUZZ_DIR/corpus/$t" -type f | wc -l)"
    res=ok
    if [[ "${RC[$t]}" != 0 ]] || grep -q -E '^(==[0-9]+== ERROR|.*panicked at)' "$lf"; then
        res="FAILED (rc ${RC[$t]}; see $lf and $FUZZ_DIR/artifacts/$t/)"
        fail=1
    fi
    printf '%-12s %14s %10s %8s %s\n' "$t" "${execs:-?}" "${rate:-?}" "$ncorp" "$res"
done
exit "$fail"
