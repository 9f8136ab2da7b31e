#!/usr/bin/env bash
# Sourced by build-fmus.sh: puts cargo-zigbuild and the zig compiler on PATH, installing them
# into target/tools/ on first use (pinned versions, from crates.io and PyPI).
#
# Why: an FMU built by the host linker needs the build machine's glibc (2.34 or newer here),
# so it would not load in tools on RHEL 8 or Ubuntu 20.04. Linking with zig against glibc 2.17
# symbols lets it load on any x86-64 Linux of the last decade; the code and its results are the
# same (tests/test_crosstool_fmus.py checks the floor; the cross-check data check the results).
CARGO_ZIGBUILD_VERSION=0.24.1
ZIGLANG_VERSION=0.17.1
FMU_GLIBC=2.17
FMU_TARGET="x86_64-unknown-linux-gnu.$FMU_GLIBC"

TOOLS="${CARGO_TARGET_DIR:-target}/tools"
if [ "$("$TOOLS/bin/cargo-zigbuild" --version 2>/dev/null)" != "cargo-zigbuild $CARGO_ZIGBUILD_VERSION" ]; then
    echo "fmu-toolchain: installing cargo-zigbuild $CARGO_ZIGBUILD_VERSION into $TOOLS" >&2
    cargo install --quiet --locked --root "$TOOLS" --version "$CARGO_ZIGBUILD_VERSION" cargo-zigbuild
fi
if [ ! -x "$TOOLS/zig/bin/zig" ] || [ "$(cat "$TOOLS/zig/.version" 2>/dev/null || true)" != "$ZIGLANG_VERSION" ]; then
    echo "fmu-toolchain: installing ziglang $ZIGLANG_VERSION into $TOOLS/zig" >&2
    rm -rf "$TOOLS/zig"
    python3 -m venv "$TOOLS/zig"
    "$TOOLS/zig/bin/python" -m pip install --quiet --disable-pip-version-check "ziglang==$ZIGLANG_VERSION"
    # the wheel's zig binary, on PATH as `zig` (it finds its lib/ through its real path)
    ln -sf "$("$TOOLS/zig/bin/python" -c 'import os, ziglang; print(os.path.join(os.path.dirname(ziglang.__file__), "zig"))')" \
        "$TOOLS/zig/bin/zig"
    echo "$ZIGLANG_VERSION" > "$TOOLS/zig/.version"
fi
PATH="$(cd "$TOOLS" && pwd)/bin:$(cd "$TOOLS/zig" && pwd)/bin:$PATH"
export PATH FMU_TARGET
