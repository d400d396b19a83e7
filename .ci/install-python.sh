#!/usr/bin/env bash
# Builds and installs the Python package (python/) into a fresh virtual
# environment on a fresh Debian machine: python3 with venv, pip and the
# headers via apt-get when missing (as .ci/install-hdf5.sh does), then
# maturin, numpy and pytest from the package registry into the venv, then
# `pip install ./python` (maturin, the PEP 517 backend, runs cargo).
# The venv is ${SIMD_SPH_VENV:-target/ci-venv} (under the ignored target/);
# it is made anew each time, so the install is the one a user gets.
# Then: "$SIMD_SPH_VENV/bin/python" -m pytest python/tests -q
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${SIMD_SPH_VENV:-target/ci-venv}"

# shellcheck source=.ci/apt.sh
source .ci/apt.sh

if ! command -v python3 >/dev/null 2>&1; then
  apt_install python3 python3-venv python3-pip python3-dev
fi
# Debian splits venv (with ensurepip) and the headers out of python3.
if ! python3 -c "import venv, ensurepip" 2>/dev/null; then
  apt_install python3-venv python3-pip
fi
if ! python3 -c "import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))"; then
  apt_install python3-dev
fi

rm -rf "$VENV"
python3 -m venv "$VENV"
VENV="$(cd "$VENV" && pwd)"  # absolute: the build hooks run in python/
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet "maturin>=1.5,<2" numpy pytest
# The venv's maturin builds it (no isolated build env to download anew);
# maturin's PEP 517 hooks run the `maturin` program, so its bin goes on PATH.
# The root workspace's target dir: the package's dependencies are the
# root's crates at the same versions, features and flags, already built by
# the test command, so only the Python layer compiles here.
CARGO_TARGET_DIR="$(pwd)/target" PATH="$VENV/bin:$PATH" "$VENV/bin/python" -m pip install --quiet --no-build-isolation ./python
"$VENV/bin/python" -c "import simd_sph, numpy; print('simd_sph', simd_sph.__version__, 'numpy', numpy.__version__)"
