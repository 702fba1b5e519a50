#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv and install kitetow into it.
#
#   bash scripts/setup.sh            core + dev tools
#   KITETOW_EXTRAS=dev,cfd bash scripts/setup.sh   also the Dedalus extra (system packages too)
#
# Idempotent: it reinstalls only when pyproject.toml or the extras changed (a stamp in .venv).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
EXTRAS=${KITETOW_EXTRAS:-dev}
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
stamp=".venv/.kitetow-stamp"
want="$(sha256sum pyproject.toml | cut -c1-16)-$EXTRAS"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  if [[ ",$EXTRAS," == *",cfd,"* ]]; then
    bash scripts/install_cfd.sh
  fi
  echo "[setup] installing kitetow[$EXTRAS] (first time: a few minutes)"
  .venv/bin/python -m pip install --quiet --upgrade pip 2>&1 | grep -v "is ignored" || true
  if [[ ",$EXTRAS," == *",deeprl,"* ]] && ! .venv/bin/python -c "import torch" 2>/dev/null; then
    # Pinned: this build of torch is the CPU one these machines hold on disk; any other torch
    # requirement lets pip resolve the default build, a multi-GB CUDA download.
    echo "[setup] installing torch==2.13.0 (CPU build) for the deeprl extra"
    .venv/bin/python -m pip install --quiet torch==2.13.0 2>&1 | grep -v "is ignored" || true
  fi
  if [[ ",$EXTRAS," == *",cfd,"* ]]; then
    # shellcheck disable=SC1091
    source scripts/cfd_env.sh
  fi
  .venv/bin/python -m pip install --quiet -e ".[$EXTRAS]" 2>&1 | grep -v "is ignored" || true
  .venv/bin/python -c "import kitetow" # fail here, not later, if the install is broken
  echo "$want" > "$stamp"
fi
