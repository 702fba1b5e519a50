#!/usr/bin/env bash
# The main job from nothing: setup, then the paper pipeline at the small default budget.
# Extra arguments go to `kitetow reproduce` (see `kitetow reproduce --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MPLBACKEND=Agg
exec .venv/bin/kitetow reproduce --scale quick "$@"
