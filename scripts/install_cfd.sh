#!/usr/bin/env bash
# System packages that Dedalus 3 needs to build from source (PyPI ships it as source only):
# FFTW (serial + MPI), Open MPI (headers, mpicc, mpirun), HDF5, pkg-config.
#
#   bash scripts/install_cfd.sh      (as root on Debian/Ubuntu; called by scripts/setup.sh
#                                     when KITETOW_EXTRAS contains cfd)
#
# It installs Debian packages and writes nothing else. When every package is already installed
# it returns at once (no apt-get update), so repeated setups stay fast.
set -euo pipefail
PKGS=(libfftw3-dev libfftw3-mpi-dev libopenmpi-dev libhdf5-dev openmpi-bin pkg-config)

missing=()
for p in "${PKGS[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "[install_cfd] system packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then
    SUDO="sudo"
  else
    echo "[install_cfd] error: need root (or sudo) to apt-get install: ${missing[*]}" >&2
    exit 1
  fi
fi
echo "[install_cfd] apt-get install ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${PKGS[@]}" >/dev/null
echo "[install_cfd] done"
