#!/usr/bin/env bash
# The main job from a fresh clone: build the FMU of the bundled case, co-simulate it with a
# lumped thermal-mass FMU from fmpy, print a table and write a plot.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup_python.sh
cargo build --release --quiet
./scripts/build_win64.sh --quiet
mkdir -p output
./target/release/sph-thermal fmu examples/emotor_cooling.toml -o output/emotor_cooling.fmu \
    --platforms linux64,win64
.venv/bin/pythonfmu build -f examples/thermal_mass.py -d output --handle-state >/dev/null
.venv/bin/python -m fmpy.cli validate output/emotor_cooling.fmu
.venv/bin/python examples/cosimulate.py output/emotor_cooling.fmu output/ThermalMass.fmu \
    --plot output/cosimulation.png
