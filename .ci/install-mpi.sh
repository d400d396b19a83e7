#!/usr/bin/env bash
# Installs what the `mpi` feature of simd-sph-tools needs on a fresh
# Debian machine: Open MPI (the library rsmpi links, its headers and
# mpicc, and mpirun for tools/tests/mpi.rs) and libclang, with which rsmpi's
# build generates its bindings to the MPI headers. Idempotent: skips what
# is already there. Run as root or with sudo.
set -euo pipefail

# shellcheck source=.ci/apt.sh
source "$(dirname "$0")/apt.sh"

# (Whole pipelines: a reader that stops early would break pipefail.)
have_libclang() {
  ldconfig -p 2>/dev/null | grep 'libclang[-.0-9]*\.so' >/dev/null
}

if ! command -v mpicc >/dev/null || ! command -v mpirun >/dev/null || ! have_libclang; then
  apt_install libopenmpi-dev openmpi-bin libclang-dev clang pkg-config
fi

mpirun --version | sed -n 1p
ldconfig -p | grep 'libclang[-.0-9]*\.so' | sed -n 1p
