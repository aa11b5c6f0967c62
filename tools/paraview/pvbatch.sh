#!/bin/sh
# pvbatch (headless ParaView) with the Python modules that tools/setup.sh --with-paraview
# unpacked, under a virtual X server when there is no display.
# Usage: tools/paraview/pvbatch.sh tools/paraview/view_run.py RUN_DIR --png OUT_DIR
pv=/opt/grainflow-pvpy/usr/lib/python3/dist-packages
[ -d "$pv" ] && export PYTHONPATH="$pv${PYTHONPATH:+:$PYTHONPATH}"
if [ -z "${DISPLAY:-}" ]; then exec xvfb-run -a pvbatch "$@"; fi
exec pvbatch "$@"
