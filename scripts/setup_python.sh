#!/usr/bin/env bash
# Creates .venv with fmpy, pythonfmu, pytest and matplotlib (once; reruns are quick).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
stamp=.venv/.requirements-installed
if [ ! -f "$stamp" ] || [ scripts/requirements.txt -nt "$stamp" ]; then
    .venv/bin/pip install --quiet --upgrade pip
    .venv/bin/pip install --quiet -r scripts/requirements.txt
    touch "$stamp"
fi
