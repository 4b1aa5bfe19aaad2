#!/usr/bin/env bash
# Runs every test: Rust (unit, validation, CLI, C API, FMI from Rust and C) and Python
# (the FMU from fmpy, and the coupled co-simulation with a pythonfmu model).
set -euo pipefail
cd "$(dirname "$0")/.."

./scripts/setup_python.sh

echo "== win64 DLL (cross-built; tests/win64.rs runs it under Wine)"
./scripts/build_win64.sh

echo "== Rust tests"
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --workspace --no-fail-fast
else
    cargo test --workspace --no-fail-fast
fi

echo "== Python tests (FMU from fmpy)"
cargo build --quiet
.venv/bin/python -m pytest tests/python -q
