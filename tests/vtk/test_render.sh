#!/bin/sh
# Renders RUN_DIR headless with the ParaView script and checks one non-blank PNG per time step.
# Usage: test_render.sh PVSCRIPT RUN_DIR OUT_DIR. Exit 0 ok, 77 skip (no usable pvbatch), else fail.
set -u
[ $# -eq 3 ] || { echo "usage: $0 PVSCRIPT RUN_DIR OUT_DIR" >&2; exit 2; }
script=$1 run_dir=$2 out_dir=$3
PVBATCH=${PVBATCH:-pvbatch}
pv=/opt/grainflow-pvpy/usr/lib/python3/dist-packages
[ -d "$pv" ] && export PYTHONPATH="$pv${PYTHONPATH:+:$PYTHONPATH}"

# CI sets GRAINFLOW_REQUIRE_RENDER=1: there a missing ParaView is a failure, not a skip.
skip() { echo "SKIP: $1"; [ "${GRAINFLOW_REQUIRE_RENDER:-0}" = 1 ] && exit 1; exit 77; }
command -v "$PVBATCH" >/dev/null 2>&1 || skip "$PVBATCH not installed"
run=""
if [ -z "${DISPLAY:-}" ]; then
  command -v xvfb-run >/dev/null 2>&1 || skip "no DISPLAY and no xvfb-run"
  run="xvfb-run -a"
fi
probe=$(mktemp /tmp/pvprobe.XXXXXX.py)
echo "import paraview.simple" >"$probe"
if ! $run "$PVBATCH" "$probe" >/dev/null 2>&1 && ! { sleep 2; $run "$PVBATCH" "$probe" >/dev/null 2>&1; }; then
  rm -f "$probe"
  skip "$PVBATCH cannot import paraview.simple (run tools/setup.sh --with-paraview)"
fi
rm -f "$probe"

rm -rf "$out_dir"
# One retry: `xvfb-run -a` can lose the race for a display number or start Xvfb too slowly
# when other jobs load the machine (seen once under ctest -j2); a second failure is real.
if ! $run "$PVBATCH" "$script" "$run_dir" --png "$out_dir" --contacts; then
  echo "render failed once (exit $?), retrying"
  sleep 2
  rm -rf "$out_dir"
  $run "$PVBATCH" "$script" "$run_dir" --png "$out_dir" --contacts || { echo "FAIL: $script"; exit 1; }
fi

/usr/bin/python3 - "$run_dir/grains.pvd" "$out_dir" <<'EOF'
import glob, os, sys
import matplotlib.image
steps = open(sys.argv[1]).read().count("<DataSet")
pngs = sorted(glob.glob(os.path.join(sys.argv[2], "frame_*.png")))
if len(pngs) != steps:
    sys.exit("FAIL: %d PNGs for %d time steps" % (len(pngs), steps))
for p in pngs:
    img = matplotlib.image.imread(p)[..., :3]
    ink = (abs(img - img[0, 0]).sum(axis=-1) > 0.05).mean()  # share of non-background pixels
    if img.shape[:2] != (800, 800) or img.min() == img.max() or ink < 0.01:
        sys.exit("FAIL: %s is blank or wrong (shape %s, ink %.4f)" % (p, img.shape, ink))
print("ok: %d non-blank PNGs" % len(pngs))
EOF
