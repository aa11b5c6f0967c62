#!/bin/sh
# Interactive pvpython with the unpacked ParaView Python modules (see tools/setup.sh).
# Usage: tools/paraview/pvpython.sh tools/paraview/view_run.py RUN_DIR [--contacts]
pv=/opt/grainflow-pvpy/usr/lib/python3/dist-packages
[ -d "$pv" ] && export PYTHONPATH="$pv${PYTHONPATH:+:$PYTHONPATH}"
exec pvpython "$@"
