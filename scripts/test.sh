#!/usr/bin/env bash
# The whole check suite, from nothing: setup, lint, format, types, architecture, tests.
# Any failing gate fails the script (non-zero exit).
set -euo pipefail
cd "$(dirname "$0")/.."
# The tests exercise the optional parts too: Dedalus (cfd: builds from source, ~2.5 min the
# first time) and hipersim (synthetic). KITETOW_EXTRAS=dev skips them (their tests then skip).
export KITETOW_EXTRAS="${KITETOW_EXTRAS:-dev,synthetic,cfd,deeprl,sweep}"
bash scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"
export MPLBACKEND=Agg
echo "[check] ruff check";         ruff check src tests benchmarks
echo "[check] ruff format --check"; ruff format --check src tests benchmarks
echo "[check] mypy";               mypy
echo "[check] import contracts";   PYTHONPATH=src lint-imports
echo "[check] pytest"
# Two worker processes (the machine's cores); a test file stays on one worker, so the kernels
# its tests share compile once. KITETOW_TEST_WORKERS=0 runs in this process.
pytest -n "${KITETOW_TEST_WORKERS:-2}" --dist loadfile --cov=kitetow --cov-report=term "$@"
