#!/usr/bin/env bash
# Installs what the `hdf5` feature of simd-sph-formats (and of
# simd-sph-tools, which forwards it) needs on a fresh
# Debian machine: the system HDF5 library that hdf5-metno links (found
# through pkg-config), and h5py + numpy for formats/tests/check_hdf5.py.
# Idempotent: skips what is already there. Run as root or with sudo.
set -euo pipefail

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi

apt_install() {
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "$@"
}

if ! pkg-config --exists hdf5 2>/dev/null; then
  apt_install libhdf5-dev pkg-config
fi

if ! python3 -c "import h5py, numpy" 2>/dev/null; then
  # pip first (a pyenv/venv python); Debian's own python3 refuses pip
  # installs (PEP 668), so fall back to its packages.
  python3 -m pip install --quiet h5py numpy || apt_install python3-h5py python3-numpy
fi

echo "HDF5 $(pkg-config --modversion hdf5)"
python3 -c "import h5py, numpy; print('h5py', h5py.__version__, 'numpy', numpy.__version__)"
