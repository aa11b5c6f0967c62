#!/bin/sh
# Renders RUN_DIR headless with the ParaView script and checks one non-blank PNG per time step,
# framed on the whole motion: per frame, the grains, the box and the box over its full stroke
# (height + 2 A, from summary.json) project inside the image (the script's JSON sidecar), the
# image border is background, the whole motion covers at least half the image (long side at
# the requested 800 px), and the intruder's disk is drawn in the intruder colour (which also
# checks the sidecar's projection against the pixels). With ffmpeg, also the --movie GIF.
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
# Without a display, the whole script runs under one `xvfb-run -a` (one X server for the probe,
# the render and its retry: starting a server per command raced with the previous one's exit
# under load, "bad X server connection. DISPLAY=:99", twice in a row in CI).
# Each test searches for a free display from its own number (from its output directory): the 2D
# and the 3D render run one after the other, and the second one's `xvfb-run -a` took :99 while
# the first one's server was still going away, then rendered against no server ("bad X server
# connection. DISPLAY=:99" twice, CI of 22 Dec 2026).
if [ -z "${DISPLAY:-}" ]; then
  command -v xvfb-run >/dev/null 2>&1 || skip "no DISPLAY and no xvfb-run"
  [ -n "${GRAINFLOW_IN_XVFB:-}" ] && skip "xvfb-run gave no DISPLAY"
  # A render that fails twice under one server (exit 75 from the inner run) gets one more try
  # under a new server; a third failure is real.
  num=$(( $(printf '%s' "$out_dir" | cksum | cut -d' ' -f1) % 500 + 100 ))
  GRAINFLOW_IN_XVFB=1 xvfb-run -a -n "$num" -s "-screen 0 1600x1200x24" sh "$0" "$@"
  rc=$?
  [ $rc -eq 75 ] || exit $rc
  echo "render failed twice under display :$num or after it; once more under a new X server"
  sleep 2
  GRAINFLOW_IN_XVFB=1 GRAINFLOW_XVFB_LAST=1 xvfb-run -a -n "$((num + 37))" -s "-screen 0 1600x1200x24" sh "$0" "$@"
  rc=$?
  [ $rc -eq 75 ] && rc=1
  exit $rc
fi
run=""
probe=$(mktemp /tmp/pvprobe.XXXXXX.py)
echo "import paraview.simple" >"$probe"
if ! $run "$PVBATCH" "$probe" >/dev/null 2>&1 && ! { sleep 2; $run "$PVBATCH" "$probe" >/dev/null 2>&1; }; then
  rm -f "$probe"
  skip "$PVBATCH cannot import paraview.simple (run tools/setup.sh --with-paraview)"
fi
rm -f "$probe"

# The movie (from the same frames) needs ffmpeg, which tools/setup.sh --with-paraview installs.
movie=""
if command -v ffmpeg >/dev/null 2>&1; then
  movie="$out_dir/movie.gif"
elif [ "${GRAINFLOW_REQUIRE_RENDER:-0}" = 1 ]; then
  echo "FAIL: no ffmpeg for --movie (run tools/setup.sh --with-paraview)"; exit 1
else
  echo "note: no ffmpeg, --movie not tested"
fi

rm -rf "$out_dir"
# One retry: `xvfb-run -a` can lose the race for a display number or start Xvfb too slowly
# when other jobs load the machine (seen once under ctest -j2); a second failure is real.
$run "$PVBATCH" "$script" "$run_dir" --png "$out_dir" --contacts ${movie:+--movie "$movie"}
rc=$?
if [ $rc -ne 0 ]; then
  echo "render failed once (exit $rc), retrying"
  sleep 2
  rm -rf "$out_dir"
  if ! $run "$PVBATCH" "$script" "$run_dir" --png "$out_dir" --contacts ${movie:+--movie "$movie"}; then
    echo "FAIL: $script"
    [ -n "${GRAINFLOW_IN_XVFB:-}" ] && [ -z "${GRAINFLOW_XVFB_LAST:-}" ] && exit 75
    exit 1
  fi
fi

/usr/bin/python3 - "$run_dir" "$out_dir" "$movie" <<'EOF'
import glob, json, os, sys
import matplotlib.image
import numpy as np
run_dir, out_dir, movie = sys.argv[1:4]
SIZE = 800  # the script's default --size: the long side
steps = open(os.path.join(run_dir, "grains.pvd")).read().count("<DataSet")
pngs = sorted(glob.glob(os.path.join(out_dir, "frame_*.png")))
if len(pngs) != steps:
    sys.exit("FAIL: %d PNGs for %d time steps" % (len(pngs), steps))
summary = json.load(open(os.path.join(run_dir, "summary.json")))
amplitude = abs(float((summary.get("shaking") or {}).get("amplitude", 0.0)))
box_w = box_h = None
try:
    import tomllib
    box = tomllib.load(open(os.path.join(run_dir, "config.toml"), "rb")).get("box", {})
    box_w, box_h = float(box["width"]), float(box["height"])
except (OSError, KeyError, ImportError, ValueError):
    pass

def inside(name, b, w, h, p):
    """b = [x0, y0, x1, y1] in pixels (origin top left) must lie in the image, 1 px in."""
    if b is None:
        sys.exit("FAIL: %s: no %s in the sidecar" % (p, name))
    if not (b[0] >= 1 and b[1] >= 1 and b[2] <= w - 1 and b[3] <= h - 1):
        sys.exit("FAIL: %s: %s %s reaches outside the %dx%d image (cut off)" % (p, name, b, w, h))

scene = None
for p in pngs:
    img = matplotlib.image.imread(p)[..., :3]
    h, w = img.shape[:2]
    ink_mask = abs(img - 1.0).sum(axis=-1) > 0.05  # non-white: the background is white
    ink = ink_mask.mean()
    if img.min() == img.max() or ink < 0.01:
        sys.exit("FAIL: %s is blank (ink %.4f)" % (p, ink))
    side = os.path.splitext(p)[0] + ".json"
    if not os.path.exists(side):
        sys.exit("FAIL: %s has no sidecar %s (projected extents)" % (p, side))
    meta = json.load(open(side))
    if meta["image"] != [w, h] or max(w, h) != SIZE:
        sys.exit("FAIL: %s is %dx%d, sidecar says %s, long side must be %d" % (p, w, h, meta["image"], SIZE))
    # Nothing cut off: the grains, the box now and over its full stroke are in the image ...
    inside("grains", meta["grains_px"], w, h, p)
    inside("box", meta["box_px"], w, h, p)
    inside("box over its stroke", meta["stroke_px"], w, h, p)
    sb, bb = meta["stroke_px"], meta["box_px"]
    if bb[1] < sb[1] - 1 or bb[3] > sb[3] + 1:
        sys.exit("FAIL: %s: box %s leaves its stroke %s" % (p, bb, sb))
    if box_w and box_h:  # ... and the stroke is the whole stroke: box height + 2 A
        scale = (sb[2] - sb[0]) / box_w
        want = (box_h + 2.0 * amplitude) * scale
        if sb[3] - sb[1] < want - 1.0:
            sys.exit("FAIL: %s: stroke is %.1f px high, box height + 2A is %.1f px" % (p, sb[3] - sb[1], want))
    # ... and the pixels agree: the border is background.
    border = np.concatenate([ink_mask[:2].ravel(), ink_mask[-2:].ravel(),
                             ink_mask[:, :2].ravel(), ink_mask[:, -2:].ravel()])
    if border.any():
        sys.exit("FAIL: %s: %d border pixels are not background (something is cut off)" % (p, border.sum()))
    # Not half empty: the pixels drawn span the image (and see the scene check below).
    for b in (meta["grains_px"], sb):
        scene = b if scene is None else [min(scene[0], b[0]), min(scene[1], b[1]),
                                         max(scene[2], b[2]), max(scene[3], b[3])]
    rows, cols = ink_mask.any(axis=1).nonzero()[0], ink_mask.any(axis=0).nonzero()[0]
    span_x, span_y = (cols[-1] - cols[0] + 1) / w, (rows[-1] - rows[0] + 1) / h
    if span_x < 0.9 or span_y < 0.9:
        sys.exit("FAIL: %s: the drawing spans only %.0f%% x %.0f%% of the image" % (p, 100 * span_x, 100 * span_y))
    # The intruder in its own colour, where the sidecar says it is.
    it = meta.get("intruder")
    if it is None:
        sys.exit("FAIL: %s: no intruder in the sidecar (the demo run has one)" % p)
    (cx, cy), r = it["centre_px"], it["radius_px"]
    yy, xx = np.mgrid[0:h, 0:w]
    d2 = (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2
    disk, ring = d2 <= (0.8 * r) ** 2, (d2 >= (1.15 * r) ** 2) & (d2 <= (1.5 * r) ** 2)
    # The intruder colour, shaded (the disks are lit spheres): its hue, not its exact value.
    rgb = np.array(meta["intruder_rgb"])
    hue = (rgb - rgb.min()) / max(rgb.max() - rgb.min(), 1e-6)
    span = img.max(axis=-1) - img.min(axis=-1)
    hue_img = (img - img.min(axis=-1)[..., None]) / np.maximum(span, 1e-6)[..., None]
    near = (np.abs(hue_img - hue).max(axis=-1) < 0.15) & (span > 0.3)
    grey = img.max(axis=-1) - img.min(axis=-1) < 0.08  # contact tubes may cross it
    seen = disk & ~grey
    share = near[seen].mean() if seen.any() else 0.0
    if r < 3 or seen.sum() < 0.3 * disk.sum() or share < 0.75 or near[ring].mean() > 0.1:
        sys.exit("FAIL: %s: intruder disk (r %.1f px at %.0f,%.0f) is %.0f%% intruder colour, the ring "
                 "around it %.0f%%" % (p, r, cx, cy, 100 * share, 100 * near[ring].mean()))
# The whole motion (the box over its stroke, the grains of every frame) covers at least half
# the image; the label and colour-bar bands take the rest.
area = (scene[2] - scene[0]) * (scene[3] - scene[1]) / float(w * h)
if area < 0.5:
    sys.exit("FAIL: the motion %s covers only %.0f%% of the %dx%d images" % (scene, 100 * area, w, h))
print("ok: %d non-blank PNGs framed on the motion (grains, box and stroke inside, border clear)" % len(pngs))
if movie:
    from PIL import Image
    n = getattr(Image.open(movie), "n_frames", 1)
    if n != steps:
        sys.exit("FAIL: %s has %d frames for %d time steps" % (movie, n, steps))
    print("ok: %s with %d frames" % (os.path.basename(movie), n))
EOF
