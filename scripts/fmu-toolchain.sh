#!/usr/bin/env bash
# Sourced by build-fmus.sh: puts cargo-zigbuild and the zig compiler on PATH, installing them
# into target/tools/ on first use (pinned versions, from PyPI).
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
VENV="$TOOLS/zig"
# Both from PyPI into one venv: cargo-zigbuild's wheel is the project's own release binary, so
# a clean machine spends seconds here instead of compiling it with cargo install (about 90 s).
want="cargo-zigbuild $CARGO_ZIGBUILD_VERSION, ziglang $ZIGLANG_VERSION"
if [ ! -x "$VENV/bin/zig" ] || [ "$(cat "$VENV/.version" 2>/dev/null || true)" != "$want" ]; then
    echo "fmu-toolchain: installing $want into $VENV" >&2
    rm -rf "$VENV"
    python3 -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        "ziglang==$ZIGLANG_VERSION" "cargo-zigbuild==$CARGO_ZIGBUILD_VERSION"
    # the wheel's zig binary, on PATH as `zig` (it finds its lib/ through its real path)
    ln -sf "$("$VENV/bin/python" -c 'import os, ziglang; print(os.path.join(os.path.dirname(ziglang.__file__), "zig"))')" \
        "$VENV/bin/zig"
    if [ "$("$VENV/bin/cargo-zigbuild" --version)" != "cargo-zigbuild $CARGO_ZIGBUILD_VERSION" ]; then
        echo "fmu-toolchain: $VENV/bin/cargo-zigbuild is not version $CARGO_ZIGBUILD_VERSION" >&2
        exit 1
    fi
    echo "$want" > "$VENV/.version"
fi
PATH="$(cd "$VENV" && pwd)/bin:$PATH"
export PATH FMU_TARGET
