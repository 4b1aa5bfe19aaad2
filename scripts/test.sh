#!/usr/bin/env bash
# Runs every test: Rust unit, validation, CLI and FMI tests (optimised test profile).
set -euo pipefail
cd "$(dirname "$0")/.."
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --workspace --no-fail-fast
else
    cargo test --workspace --no-fail-fast
fi
