#!/bin/sh
# pvbatch (headless ParaView) with the Python modules that tools/setup.sh --with-paraview
# unpacked, under a virtual X server when there is no display.
# Usage: tools/paraview/pvbatch.sh tools/paraview/view_run.py RUN_DIR --png OUT_DIR
# Under load `xvfb-run -a` can lose the race for a display number or start Xvfb too slowly
# ("bad X server connection", "Xvfb failed to start"): such a failure is retried once after
# 2 s, as tests/vtk/test_render.sh does; any other failure is passed on at once.
pv=/opt/grainflow-pvpy/usr/lib/python3/dist-packages
[ -d "$pv" ] && export PYTHONPATH="$pv${PYTHONPATH:+:$PYTHONPATH}"
[ -n "${DISPLAY:-}" ] && exec pvbatch "$@"
command -v xvfb-run >/dev/null 2>&1 || { echo "pvbatch.sh: no DISPLAY and no xvfb-run (apt-get install xvfb)" >&2; exit 1; }

err=$(mktemp /tmp/pvbatch.XXXXXX) || exit 1
trap 'rm -f "$err" "$err.rc"' EXIT
# stderr is shown as it comes and kept in $err; the exit status goes through $err.rc.
run_once() {
  { { xvfb-run -a pvbatch "$@" 2>&1 1>&3 3>&-; echo $? >"$err.rc"; } | tee "$err" >&2; } 3>&1
  return "$(cat "$err.rc")"
}
run_once "$@" && exit 0
rc=$?
if grep -q -e "bad X server connection" -e "Xvfb failed to start" -e "cannot open display" "$err"; then
  echo "pvbatch.sh: the X server did not start (exit $rc), retrying once" >&2
  sleep 2
  run_once "$@" && exit 0
  rc=$?
fi
exit "$rc"
