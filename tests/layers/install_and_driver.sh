#!/bin/sh
# usage: install_and_driver.sh CMAKE BUILD_DIR DRIVER_SOURCE WORK
# Installs the build into WORK/prefix, configures and builds the sample driver against it
# (find_package(grainflow) only: no path into the source or build tree), and runs it.
set -eu
cmake=$1 build=$2 src=$3 work=$4
rm -rf "$work"
mkdir -p "$work"
"$cmake" --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/lib/cmake/grainflow/grainflowConfig.cmake"
test -f "$work/prefix/include/grainflow/engine/sim/simulation.hpp"
"$cmake" -S "$src" -B "$work/driver" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log"
"$cmake" --build "$work/driver" -j2 > "$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
"$work/driver/grainflow_driver"
