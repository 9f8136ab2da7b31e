#!/usr/bin/env bash
# Builds target/fmu/PID2018.ssp from the packaged FMUs (run scripts/build-fmus.sh first): the
# plant and the controller with the benchmark's wiring (plant Tsec_evap_out, TSH -> controller
# measurements; controller Av, N -> plant), the system inputs Tsec_evap_out_ref, TSH_ref,
# Tc_sec_in, Te_sec_in, and the default parameter values (C1, no learning, Ts = 1 s) in
# resources/PID2018.ssv. The wiring is defined once, in harness/src/pid2018/mod.rs.
# Extra arguments are passed on, e.g. --param controller.lffc=2.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
OUT="$TARGET_DIR/fmu"
for f in RefrigerationPlant PidLffcController; do
    if [ ! -f "$OUT/$f.fmu" ]; then
        echo "build-ssp: $OUT/$f.fmu is missing: run scripts/build-fmus.sh first" >&2
        exit 1
    fi
done
cargo build --release --quiet -p harness
"$TARGET_DIR/release/harness" ssp-pack --pid2018 \
    --plant "$OUT/RefrigerationPlant.fmu" \
    --controller "$OUT/PidLffcController.fmu" \
    --output "$OUT/PID2018.ssp" "$@"
