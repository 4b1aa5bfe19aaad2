#!/usr/bin/env bash
# Cross-builds the win64 FMU binary from Linux:
# target/x86_64-pc-windows-gnu/release/sph_thermal.dll (release, symbols stripped), which
# `sph-thermal fmu` then packs as binaries/win64/sph_thermal.dll.
# Installs what it needs when missing: the Rust target (rustup) and Debian's MinGW-w64 linker
# (gcc-mingw-w64-x86-64, apt-get; as root or through sudo). The linker is named in
# .cargo/config.toml.
set -euo pipefail
cd "$(dirname "$0")/.."

triple=x86_64-pc-windows-gnu
if ! rustup target list --installed | grep -qx "$triple"; then
    echo "== rustup target add $triple"
    rustup target add "$triple"
fi
if ! command -v x86_64-w64-mingw32-gcc >/dev/null; then
    echo "== apt-get install gcc-mingw-w64-x86-64"
    sudo=()
    [ "$(id -u)" -eq 0 ] || sudo=(sudo)
    export DEBIAN_FRONTEND=noninteractive
    "${sudo[@]}" apt-get update -qq
    "${sudo[@]}" apt-get install -y -qq gcc-mingw-w64-x86-64
fi
# The Rust API and CLI are not needed in the DLL's build: --lib.
cargo build --release --lib --target "$triple" "$@"
ls -l "target/$triple/release/sph_thermal.dll"
