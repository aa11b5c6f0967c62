#!/bin/sh
# Installs grainflow's Debian build and test dependencies, only those still missing (a second
# run does nothing). --with-lammps adds LAMMPS, Open MPI and GNU time (peak RSS) for the peer benchmarks
# (tools/bench.py peer, tools/bench_3d.py); they may be combined. --with-paraview also installs
# ParaView for the rendering test and the viewer: python3-paraview conflicts with libvtk9-dev in Debian 12, so its Python modules are
# unpacked into /opt/grainflow-pvpy instead of installed (tools/paraview/pvbatch.sh uses them).
set -eu
pkgs="cmake ninja-build g++ libtbb-dev libeigen3-dev catch2 libvtk9-dev libtomlplusplus-dev python3-matplotlib clang-format libcli11-dev nlohmann-json3-dev pybind11-dev python3-dev python3-numpy python3-pytest libopenmpi-dev openmpi-bin"
with_pv=0
for arg in "$@"; do
  case "$arg" in
    --with-paraview) with_pv=1; pkgs="$pkgs paraview xvfb ffmpeg" ;;
    --with-lammps) pkgs="$pkgs lammps openmpi-bin time" ;;
    *) echo "setup: unknown option '$arg' (expected --with-paraview or --with-lammps)" >&2; exit 2 ;;
  esac
done
missing=""
for p in $pkgs; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
if [ -n "$missing" ]; then
  echo "setup: installing$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi
if [ $with_pv -eq 1 ] && [ ! -d /opt/grainflow-pvpy/usr/lib/python3/dist-packages/paraview ]; then
  echo "setup: unpacking python3-paraview into /opt/grainflow-pvpy"
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download python3-paraview >/dev/null 2>&1 || { $SUDO apt-get update -qq && apt-get download python3-paraview >/dev/null; })
  $SUDO mkdir -p /opt/grainflow-pvpy
  $SUDO dpkg -x "$tmp"/python3-paraview_*.deb /opt/grainflow-pvpy
  rm -rf "$tmp"
fi
exit 0
