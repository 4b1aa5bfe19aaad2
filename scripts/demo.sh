#!/usr/bin/env bash
# Builds the solver, runs the bundled slab case and plots SPH against the closed form.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
./target/release/sph-thermal check examples/slab.toml
./target/release/sph-thermal run examples/slab.toml
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
    .venv/bin/pip install --quiet --upgrade pip
    .venv/bin/pip install --quiet -r scripts/requirements.txt
fi
.venv/bin/python scripts/plot_validation.py
