#!/usr/bin/env bash
# Release-builds every FMU (linked by zig against glibc 2.17 symbols, see fmu-toolchain.sh) and
# packages it into target/fmu/ with fmi2-package.
# The list below is the only place FMUs are named; an FMU whose modelDescription
# does not exist yet is skipped with a note.
set -euo pipefail
cd "$(dirname "$0")/.."

TARGET_DIR="${CARGO_TARGET_DIR:-target}"
OUT="$TARGET_DIR/fmu"
mkdir -p "$OUT"

# name | cargo package | cargo target args | built library (under the target's release/) | modelDescription | resources dir or - | documentation dir or -
FMUS="
FirstOrderLag|fmi2|--example first_order_lag|examples/libfirst_order_lag.so|fmi2/tests/data/FirstOrderLag.xml|-|-
RefrigerationPlant|fmu-plant|--lib|libfmu_plant.so|modelDescription/RefrigerationPlant.xml|-|docs/fmu/RefrigerationPlant
PidLffcController|fmu-controller|--lib|libfmu_controller.so|modelDescription/PidLffcController.xml|fmu-controller/resources|docs/fmu/PidLffcController
"

cargo build --release --quiet -p fmi2 --bin fmi2-package --bin fmi2-md
PACKAGER="$TARGET_DIR/release/fmi2-package"
# shellcheck source=scripts/fmu-toolchain.sh
source scripts/fmu-toolchain.sh

built=0
while IFS='|' read -r name pkg targs lib xml res doc; do
    [ -z "$name" ] && continue
    if [ ! -f "$xml" ]; then
        echo "build-fmus: skipping $name ($xml does not exist yet)"
        continue
    fi
    # shellcheck disable=SC2086  # targs is a word list on purpose
    cargo zigbuild --release --quiet -p "$pkg" $targs --target "$FMU_TARGET"
    args=(--model-description "$xml" --binary "$TARGET_DIR/x86_64-unknown-linux-gnu/release/$lib" --out "$OUT/$name.fmu")
    if [ "$res" != "-" ]; then
        args+=(--resources "$res")
    fi
    if [ "$doc" != "-" ]; then
        args+=(--documentation "$doc")
    fi
    "$PACKAGER" "${args[@]}"
    built=$((built + 1))
done <<< "$FMUS"

if [ "$built" -eq 0 ]; then
    echo "build-fmus: no FMU was built" >&2
    exit 1
fi
