#!/usr/bin/env bash
# System libraries the default build links: HDF5 (snapshots, `hdf5` feature).
# Installed with apt-get when missing; a no-op when they are there.
set -euo pipefail
if [ ! -e /usr/include/hdf5/serial/hdf5.h ] && ! pkg-config --exists hdf5 2>/dev/null; then
  echo "== installing libhdf5-dev (HDF5 snapshots)"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq libhdf5-dev pkg-config
fi
