#!/usr/bin/env bash
# Everything CI runs; exits non-zero on the first failure. Idempotent: the venv is
# rebuilt only when tests/requirements.txt changes.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n== %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy"
cargo clippy --quiet --workspace --all-targets -- -D warnings

# The FMUs come first: the harness's and the importer's tests drive the packaged FMUs.
step "build FMUs"
bash scripts/build-fmus.sh
step "build SSP"
bash scripts/build-ssp.sh

step "python environment (.venv)"
VENV=.venv
STAMP="$VENV/.requirements.sha256"
want="$(sha256sum tests/requirements.txt | cut -d' ' -f1)"
if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$STAMP" 2>/dev/null || true)" != "$want" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
    echo "$want" > "$STAMP"
else
    echo "up to date"
fi

# After the venv: the documented-commands test runs the README's Python lines too.
# The `ci` profile (Cargo.toml): release speed, a fraction of the release profile's link time.
step "cargo test (ci profile)"
cargo test --workspace --profile ci

# The committed plant models and C1/C2 gains against the plant FMU as built now (benchmark.md
# §4): gains cannot drift from the plant, C1 never touches a limit, C2 beats C1.
step "identify --check"
cargo run --profile ci --quiet -p harness --example identify -- --check --out target/identify-check.json

if command -v valgrind >/dev/null; then
    step "valgrind: fmi2 importer + export runtime"
    exe="$(cargo test --workspace --profile ci --no-run 2>&1 \
        | sed -n 's/.*Executable tests\/first_order_lag.rs (\(.*\))/\1/p')"
    if [ -z "$exe" ] || [ ! -x "$exe" ]; then
        echo "cannot find the fmi2 first_order_lag test binary" >&2
        exit 1
    fi
    # RUST_BACKTRACE=0: the panic-guard test would otherwise leave std's backtrace caches in the
    # unloaded FMU, which valgrind reports as lost.
    # The fmi2Fatal case is skipped: after fmi2Fatal the standard forbids fmi2FreeInstance,
    # so its instance is leaked on purpose.
    RUST_BACKTRACE=0 valgrind -q --error-exitcode=9 --leak-check=full \
        --errors-for-leak-kinds=definite "$exe" --test-threads=1 -q \
        --skip injected_warning_nan_error_and_fatal
fi

# Seeded call-sequence and importer fuzzing of every FMU (about 20 s), and a subset under
# valgrind (about 40 s); `scripts/fuzz.sh 100000 1000` is the long run.
step "fuzz"
FMI2_FUZZ_VALGRIND=40 bash scripts/fuzz.sh 3000 100


step "pytest"
set +e
"$VENV/bin/python" -m pytest -q tests
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests: that is a failure here" >&2
    exit 1
fi
exit "$rc"
