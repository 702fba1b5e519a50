# shellcheck shell=bash
# Build environment for `pip install dedalus` on Debian/Ubuntu. Source it, do not run it:
#
#   source scripts/cfd_env.sh && pip install -e ".[dev,cfd]"
#
# Dedalus' setup does not find Debian's Open MPI and FFTW by itself ("mpi.h: No such file or
# directory"); point it at them through the machine's multiarch directory (for example
# x86_64-linux-gnu or aarch64-linux-gnu) and build with mpicc.
# (Sourced into scripts/setup.sh, which runs with `set -euo pipefail`: no exit, no unset vars.)

_kt_ma="$(gcc -print-multiarch 2>/dev/null || true)"
if [ -z "$_kt_ma" ]; then
  _kt_ma="$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || true)"
fi
if [ -z "$_kt_ma" ]; then
  _kt_ma="$(uname -m)-linux-gnu"
fi
_kt_lib="/usr/lib/${_kt_ma}"

_kt_mpi_inc="${_kt_lib}/openmpi/include"
_kt_mpi_lib="${_kt_lib}/openmpi/lib"
if [ ! -f "${_kt_mpi_inc}/mpi.h" ] && command -v mpicc >/dev/null 2>&1; then
  # Not the Debian layout: ask the compiler wrapper.
  _kt_mpi_inc="$(mpicc --showme:incdirs 2>/dev/null | awk '{print $1}')"
  _kt_mpi_lib="$(mpicc --showme:libdirs 2>/dev/null | awk '{print $1}')"
fi

export MPI_INCLUDE_PATH="${_kt_mpi_inc}"
export MPI_LIBRARY_PATH="${_kt_mpi_lib}"
export FFTW_INCLUDE_PATH="/usr/include"
export FFTW_LIBRARY_PATH="${_kt_lib}"
export CC="mpicc"
if [ ! -f "${MPI_INCLUDE_PATH}/mpi.h" ]; then
  echo "[cfd_env] warning: mpi.h not found in ${MPI_INCLUDE_PATH}; run scripts/install_cfd.sh" >&2
fi
echo "[cfd_env] multiarch ${_kt_ma}: MPI ${MPI_INCLUDE_PATH}, FFTW ${FFTW_LIBRARY_PATH}, CC=${CC}"
unset _kt_ma _kt_lib _kt_mpi_inc _kt_mpi_lib
