#!/usr/bin/env bash
# Seeded FMI call-sequence fuzzing of every FMU in target/fmu/, and importer fuzzing with
# mutated copies of them (fmi2/src/bin/fmi2-fuzz.rs says what is checked).
#   scripts/fuzz.sh [SEQUENCES per FMU] [ARCHIVES per FMU] [SEED]
# CI runs the defaults; `scripts/fuzz.sh 100000 1000` is the long run. A finding prints
# `--only K`: `target/release/fmi2-fuzz --only K --seed SEED FMU` replays it with its trace.
# FMI2_FUZZ_VALGRIND=N also runs N sequences per FMU under valgrind (no invalid access allowed).
set -euo pipefail
cd "$(dirname "$0")/.."
SEQUENCES="${1:-2000}"
ARCHIVES="${2:-60}"
SEED="${3:-20261217}"
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p fmi2 --bin fmi2-fuzz
FUZZ="$TARGET_DIR/release/fmi2-fuzz"
shopt -s nullglob
fmus=("$TARGET_DIR"/fmu/*.fmu)
if [ "${#fmus[@]}" -eq 0 ]; then
    echo "fuzz: no FMU in $TARGET_DIR/fmu (run scripts/build-fmus.sh)" >&2
    exit 1
fi
start=$(date +%s)
# A crash ends the process with a signal: set -e turns it into a failure of this script.
"$FUZZ" --seed "$SEED" --sequences "$SEQUENCES" --archives "$ARCHIVES" --time-limit 10 "${fmus[@]}"
echo "fuzz: ${#fmus[@]} FMUs x $SEQUENCES sequences + $ARCHIVES archives in $(( $(date +%s) - start )) s"
if [ -n "${FMI2_FUZZ_VALGRIND:-}" ] && command -v valgrind >/dev/null; then
    # Invalid reads/writes are errors (exit 9); leaks are not checked here (fmi2Fatal-free
    # sequences free everything, but the importer keeps FMU libraries mapped by design).
    valgrind -q --error-exitcode=9 --leak-check=no "$FUZZ" --seed "$SEED" \
        --sequences "$FMI2_FUZZ_VALGRIND" --archives 3 --time-limit 120 "${fmus[@]}"
    echo "fuzz: valgrind clean on $FMI2_FUZZ_VALGRIND sequences per FMU"
fi
