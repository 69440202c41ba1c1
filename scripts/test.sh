#!/usr/bin/env bash
# Lint, type-check and run the whole test suite (slow and browser tests included).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl}
export HF_HUB_OFFLINE=1
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
mkdir -p artifacts
.venv/bin/ruff check kuri_customizer tests benchmarks
.venv/bin/ruff format --check kuri_customizer tests benchmarks
.venv/bin/mypy kuri_customizer tests benchmarks
.venv/bin/python -m pytest "$@"
