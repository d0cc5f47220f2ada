#!/usr/bin/env bash
# The system packages a fresh Debian machine needs, installed with apt-get
# (through sudo when not root) only when missing; a no-op when they are there:
# - a C compiler (zstd-sys and aws-lc-sys build C code): build-essential;
# - HDF5 for the snapshots (`hdf5` feature): libhdf5-dev, pkg-config;
# - python3-venv for the Python tools' virtual environment, and Python's C
#   headers (python3-dev) and cmake to build the baryon_msgs package;
# - iproute2 and util-linux (ip, unshare) for the DDS test's loopback-only namespace;
# - Open MPI for multi-process runs (`mpi` feature: libopenmpi-dev, openmpi-bin)
#   and libclang-dev, which rsmpi's bindings are generated with.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
command -v cc >/dev/null || missing+=(build-essential)
if [ ! -e /usr/include/hdf5/serial/hdf5.h ] && ! pkg-config --exists hdf5 2>/dev/null; then
  missing+=(libhdf5-dev pkg-config)
fi
if ! python3 -c 'import ensurepip, venv' 2>/dev/null; then missing+=(python3-venv); fi
if ! python3 -c 'import os, sysconfig; assert os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h"))' 2>/dev/null; then
  missing+=(python3-dev)
fi
command -v cmake >/dev/null || missing+=(cmake)
command -v c++ >/dev/null || missing+=(g++)
command -v ip >/dev/null || missing+=(iproute2)
command -v unshare >/dev/null || missing+=(util-linux)
command -v mpirun >/dev/null || missing+=(openmpi-bin)
[ -e /usr/lib/x86_64-linux-gnu/openmpi/include/mpi.h ] || [ -e /usr/include/x86_64-linux-gnu/mpi.h ] \
  || pkg-config --exists ompi 2>/dev/null || missing+=(libopenmpi-dev)
# libclang itself (libclang-NN.so or libclang.so), not libclang-cpp, which
# other packages bring and bindgen cannot use.
ls /usr/lib/llvm-*/lib/libclang.so* >/dev/null 2>&1 || ls /usr/lib/x86_64-linux-gnu/libclang-[0-9]*.so* >/dev/null 2>&1 \
  || missing+=(libclang-dev)
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing ${missing[*]}"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq "${missing[@]}"
fi
