#!/usr/bin/env bash
# Installs swiftsimio (SWIFT's own analysis library) for the swiftsimio
# checks of the HDF5 snapshots (tools/tests/check_swiftsimio.py), in a venv
# of its own under target/ so that neither the system Python (Debian's
# refuses pip, PEP 668) nor another venv is touched. Prints the venv's
# python; .ci/run passes it to the tests as SIMD_SPH_SWIFTSIMIO_PYTHON.
# Idempotent: an existing venv that imports swiftsimio is kept.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV="${SIMD_SPH_SWIFTSIMIO_VENV:-$PWD/target/venv-swiftsimio}"
# The version the checks were written against (its reader, units and
# projection kernel); a newer one may change what it expects of a file.
SPEC="swiftsimio==12.4.0"

if "$VENV/bin/python" -c "import swiftsimio, h5py, numpy" 2>/dev/null; then
  echo "$VENV/bin/python"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi

mkdir -p "$(dirname "$VENV")"
if ! python3 -m venv "$VENV" >/dev/null 2>&1; then
  # Debian's python3 ships venv (and ensurepip) separately.
  $SUDO apt-get update >/dev/null
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
    python3-venv >/dev/null
  rm -rf "$VENV"
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet "$SPEC" h5py numpy >&2
"$VENV/bin/python" -c "import swiftsimio; print('swiftsimio', swiftsimio.__version__)" >&2
echo "$VENV/bin/python"
