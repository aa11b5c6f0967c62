#!/usr/bin/env pvpython
# Shows a grainflow run (RUN_DIR/grains.pvd, box.pvd, contacts.pvd, wall_contacts.pvd) in
# ParaView: grains as disks of their true radius coloured by speed, the intruder (type 1) in its
# own colour, the box, a time/cycle label; the camera is framed on the whole motion (the box
# over its full stroke and the highest grain of the frames shown). With --png/--movie it
# renders headless and exits.
"""Usage: pvpython view_run.py RUN_DIR [--contacts] [--png OUTDIR] [--movie OUT.mp4|OUT.gif|OUT.apng]
                               [--frames K] [--size PX] [--fps N] [--vrange MIN MAX]
Headless: tools/paraview/pvbatch.sh tools/paraview/view_run.py RUN_DIR --png OUTDIR

Units (grainflow's): lengths in mean grain radii, g = 1, density 1/pi per area, so the time
unit is sqrt(mean radius / g) and the force unit is the weight of a grain of mean radius.
With --png, each OUTDIR/frame_NNNNN.png has a sidecar frame_NNNNN.json: the image size and
the projected bounding boxes (pixels, origin top left, y down) of the grains, the box and the
box over its full stroke, and the intruder's disk; tests/vtk/test_render.sh checks them."""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

from paraview.simple import (Clip, ColorBy, CreateView, GetColorTransferFunction, GetScalarBar,
                             Glyph, PVDReader, PythonAnnotation, Render, SaveScreenshot,
                             SetActiveView, Show, Text, Threshold, Transform, Tube)

# Colours: grains in a light-to-dark blue sequential map (ColorBrewer Blues, without its
# two lightest steps so slow grains stay visible on white), the intruder in a flat orange,
# contacts in greys (light = weak, black = strong), the walls black. No hue is in two maps.
GRAIN_MAP = [(0.0, (0.620, 0.792, 0.882)), (0.33, (0.420, 0.682, 0.839)),
             (0.67, (0.129, 0.443, 0.710)), (1.0, (0.031, 0.188, 0.420))]
CONTACT_MAP = [(0.0, (0.50, 0.50, 0.50)), (1.0, (0.0, 0.0, 0.0))]
INTRUDER_RGB = (0.902, 0.333, 0.051)  # ColorBrewer orange #e6550d
INK = [0.0, 0.0, 0.0]
INTRUDER_KEY = "intruder"
MOVIE_TOOL = "ffmpeg"  # Debian package ffmpeg (tools/setup.sh --with-paraview installs it)


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run_dir")
    p.add_argument("--contacts", action="store_true",
                   help="show contacts.pvd as tubes and wall_contacts.pvd (if any) as dots,\n"
                        "in greys by normal force")
    p.add_argument("--png", metavar="OUTDIR",
                   help="render OUTDIR/frame_%%05d.png (+ .json sidecar) and exit")
    p.add_argument("--movie", metavar="OUT",
                   help="render the frames and write a movie with ffmpeg (Debian package\n"
                        "ffmpeg): OUT.mp4 (H.264), OUT.gif or OUT.apng (animated PNG);\n"
                        "the frames go to --png OUTDIR if given, else to a temporary folder")
    p.add_argument("--fps", type=float, default=5.0, help="with --movie: frames per second (5)")
    p.add_argument("--frames", type=int, metavar="K",
                   help="with --png/--movie: only the last K steps")
    p.add_argument("--size", type=int, default=800,
                   help="long side of the image in pixels (800); the other side follows\n"
                        "the framed extent (the box over its stroke and the grains)")
    p.add_argument("--vrange", type=float, nargs=2, metavar=("MIN", "MAX"),
                   help="speed colour range (default: range over the shown steps)")
    args = p.parse_args(argv)
    if args.size < 100:
        p.error("--size must be >= 100")
    if args.frames is not None and args.frames < 1:
        p.error("--frames must be >= 1")
    if not args.fps > 0:
        p.error("--fps must be > 0")
    if args.movie:
        ext = os.path.splitext(args.movie)[1].lower()
        if ext not in (".mp4", ".gif", ".apng"):
            p.error("--movie %s: the name must end in .mp4, .gif or .apng" % args.movie)
        if shutil.which(MOVIE_TOOL) is None:
            p.exit(2, "view_run.py: --movie needs ffmpeg, which is not installed "
                      "(apt-get install ffmpeg, or tools/setup.sh --with-paraview)\n")
    return args


def open_pvd(run_dir, name, required=False):
    path = os.path.join(run_dir, name + ".pvd")
    if not os.path.exists(path):
        if required:
            sys.exit("view_run.py: no " + path)
        return None
    return PVDReader(registrationName=name, FileName=path)


def pvd_steps(run_dir, name):
    """Step numbers of the frames, from the file names (grains/grains_001500.vtp), by time."""
    try:
        text = open(os.path.join(run_dir, name + ".pvd")).read()
    except OSError:
        return {}
    out = {}
    for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text):
        m = re.search(r"_(\d+)\.vt[a-z]$", f)
        if m:
            out[float(t)] = int(m.group(1))
    return out


def read_run_info(run_dir):
    """What the labels and the framing need from summary.json and config.toml (both optional)."""
    info = {"amplitude": 0.0, "omega": 0.0, "period": 0.0, "start_time": None,
            "start_angle": None, "standard_units": False, "dt": 0.0, "dimension": 2, "depth": 0.0}
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        summary = {}
    shaking = summary.get("shaking") or {}
    info["amplitude"] = abs(float(shaking.get("amplitude", 0.0) or 0.0))
    info["omega"] = float(shaking.get("omega", 0.0) or 0.0)
    info["period"] = float(shaking.get("period", 0.0) or 0.0)
    if info["period"] <= 0 and info["omega"] > 0:
        info["period"] = 2.0 * math.pi / info["omega"]
    if info["omega"] <= 0 and info["period"] > 0:
        info["omega"] = 2.0 * math.pi / info["period"]
    config = {}
    try:
        import tomllib
        with open(os.path.join(run_dir, "config.toml"), "rb") as f:
            config = tomllib.load(f)
    except Exception:  # no config.toml (older runs) or no tomllib: fall back below
        config = {}
    sh = config.get("shaking", {})
    info["dt"] = dt = float(summary.get("dt", 0.0) or 0.0)
    info["dimension"] = int(config.get("simulation", {}).get("dimension", 2))
    info["depth"] = float(config.get("box", {}).get("depth", 0.0))
    if config:
        start_steps = int(sh.get("start_steps", 0))
        info["start_time"] = float(sh.get("start_time", 0.0)) + start_steps * dt
        info["start_angle"] = 2.0 * math.pi * float(sh.get("start_phase", 0.0))
        # The units are grainflow's (mean radius 1, density 1/pi, |g| = 1) unless changed.
        part = config.get("particles", {})
        g = config.get("gravity", {}).get("vector", [0.0, -1.0])
        info["standard_units"] = (
            "file" not in part
            and abs(float(part.get("radius", 1.0)) - 1.0) < 1e-12
            and abs(float(part.get("density", 1.0 / math.pi)) * math.pi - 1.0) < 1e-9
            and abs(math.sqrt(sum(float(c) ** 2 for c in g)) - 1.0) < 1e-9)
    return info


def stroke(info):
    """(lowest, highest) box offset over a full stroke of the shaking, relative to rest."""
    a = info["amplitude"]
    if a <= 0:
        return 0.0, 0.0
    if info["start_angle"] is None:  # phase unknown: y = A [sin(w tau + phi) - sin(phi)] for any phi
        return -2.0 * a, 2.0 * a
    s = math.sin(info["start_angle"])
    return min(0.0, a * (-1.0 - s)), max(0.0, a * (1.0 - s))


def offset(info, t):
    """The box offset y_box(t) from rest, or None when the shaking's start is not known."""
    if info["amplitude"] <= 0 or info["omega"] <= 0:
        return 0.0
    if info["start_time"] is None:
        return None
    if t < info["start_time"]:
        return 0.0
    a, phi = info["amplitude"], info["start_angle"]
    return a * (math.sin(info["omega"] * (t - info["start_time"]) + phi) - math.sin(phi))


def cycles(info, t):
    """Cycles of the shaking since it started (None without shaking, -1 before the start)."""
    if info["omega"] <= 0 or info["amplitude"] <= 0:
        return None
    t0 = info["start_time"] or 0.0
    if t < t0:
        return -1.0
    return info["omega"] * (t - t0) / (2.0 * math.pi)


def label_expression(info):
    """The label as a PythonAnnotation expression of t_value (interactive use)."""
    parts = []
    if info["dt"] > 0:
        parts.append("'step %%d   ' %% round(t_value / %r)" % info["dt"])
    parts.append("'t = %.2f' % t_value")
    if info["omega"] > 0 and info["amplitude"] > 0:
        t0, w = info["start_time"] or 0.0, info["omega"] / (2.0 * math.pi)
        parts.append("('   cycle %%.2f' %% ((t_value - %r) * %r) if t_value >= %r "
                     "else '   before shaking')" % (t0, w, t0))
    return " + ".join(parts)


def units(info):
    if info["standard_units"]:
        return {"speed": "speed\n(mean radius / time unit)",
                "force": "normal force\n(weight of a mean grain)"}
    return {"speed": "speed\n(length units / time unit)",
            "force": "normal force\n(force units)"}


def array_range(reader, association, name, times):
    """Range of an array (magnitude for vectors) over the given times, read from the files."""
    lo, hi = float("inf"), float("-inf")
    for t in times:
        reader.UpdatePipeline(t)
        data = reader.PointData if association == "POINTS" else reader.CellData
        if name in data.keys() and data[name].GetNumberOfTuples() > 0:
            r = data[name].GetRange(-1)
            lo, hi = min(lo, r[0]), max(hi, r[1])
    return (lo, hi if hi > lo else lo + 1.0) if lo <= hi else (0.0, 1.0)


def grain_state(reader, t):
    """Disk bounds [xmin, xmax, ymin, ymax] of all grains at t, the intruder (x, y, r) or None,
    and the largest radius."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    reader.UpdatePipeline(t)
    data = reader.GetClientSideObject().GetOutputDataObject(0)
    if data is None or data.GetNumberOfPoints() == 0:
        return None, None, 0.0
    xy = vtk_to_numpy(data.GetPoints().GetData())[:, :2]
    radius_array = data.GetPointData().GetArray("radius")
    r = vtk_to_numpy(radius_array) if radius_array is not None else 0.0 * xy[:, 0]
    bounds = [float((xy[:, 0] - r).min()), float((xy[:, 0] + r).max()),
              float((xy[:, 1] - r).min()), float((xy[:, 1] + r).max())]
    intruder = None
    type_array = data.GetPointData().GetArray("type")
    if type_array is not None:
        types = vtk_to_numpy(type_array)
        hits = (types == 1).nonzero()[0]
        if len(hits):
            i = int(hits[0])
            intruder = (float(xy[i, 0]), float(xy[i, 1]), float(r[i]))
    return bounds, intruder, float(r.max())


def union(a, b):
    if a is None:
        return list(b) if b is not None else None
    if b is None:
        return list(a)
    return [min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])]


def scene_bounds(box, grains, info, times, shown_times):
    """World rectangle that holds the box over its full stroke and every grain shown."""
    stroke_bounds = None
    if box is not None:
        frames = []
        for t in times:
            box.UpdatePipeline(t)
            b = box.GetDataInformation().GetBounds()
            if b[0] <= b[1]:
                frames.append((t, list(b[:4])))
        # The box at rest: a frame's bounds less the box offset at its time when the shaking
        # is known, else the frame at t = 0 (the box never moves before), else all frames.
        rest = None
        for t, b in frames:
            dy = offset(info, t)
            if dy is not None:
                rest = union(rest, [b[0], b[1], b[2] - dy, b[3] - dy])
        if rest is None:
            at_zero = [b for t, b in frames if abs(t) < 1e-12]
            rest = at_zero[0] if at_zero else None
            for t, b in ([] if at_zero else frames):
                rest = union(rest, b)
        if rest is not None:
            lo, hi = stroke(info)
            moving = info["start_time"] is None or shown_times[-1] > info["start_time"]
            if not moving:
                lo = hi = 0.0
            stroke_bounds = [rest[0], rest[1], rest[2] + lo, rest[3] + hi]
    grain_bounds = None
    for t in shown_times:
        b, _, _ = grain_state(grains, t)
        grain_bounds = union(grain_bounds, b)
    return union(stroke_bounds, grain_bounds), stroke_bounds


class Layout:
    """Pixels of the image: the scene rectangle (world bounds at `scale` px per unit), a band
    above it for the label and a band for the colour bars, at the scene's right (tall scenes)
    or below it (wide ones), whichever leaves the scene larger. The long side is `size`."""

    def __init__(self, bounds, size, bar_count, label_chars=0, key_chars=0):
        f = size / 800.0
        self.font = max(10, int(round(22 * f)))  # >= 9 pt when a 600 px image is printed 85 mm wide
        self.pad = int(round(12 * f))
        self.bar_count = bar_count
        self.bounds = bounds
        # The label and the intruder key share the top band's line when they fit (text is
        # about half a font size per character), else the key gets a second line.
        self.key_below = False
        self._fit(size, int(round(2.2 * self.font)) + self.pad)
        if key_chars and (label_chars + key_chars + 4) * 0.5 * self.font > self.width - 2 * self.pad:
            self.key_below = True
            self._fit(size, int(round(3.4 * self.font)) + self.pad)

    def _fit(self, size, top):
        f = size / 800.0
        self.top = top
        bounds, bar_count = self.bounds, self.bar_count
        w = max(bounds[1] - bounds[0], 1e-9)
        h = max(bounds[3] - bounds[2], 1e-9)
        side = int(round(140 * f)) + self.pad if bar_count else self.pad
        below = int(round(125 * f)) + self.pad if bar_count else self.pad
        s_right = min((size - self.top - self.pad) / h, (size - self.pad - side) / w)
        s_below = min((size - self.top - below) / h, (size - 2 * self.pad) / w)
        self.bars_below = bool(bar_count) and s_below > 1.05 * s_right
        self.right, self.bottom_band = (self.pad, below) if self.bars_below else (side, self.pad)
        self.scale = s_below if self.bars_below else s_right
        width = int(math.ceil(w * self.scale)) + self.pad + self.right
        height = int(math.ceil(h * self.scale)) + self.top + self.bottom_band
        # Room for the label, and for the bars along the band (the long side stays `size`).
        width = max(width, int(round((0.85 if self.bars_below and bar_count > 1 else 0.45) * size)))
        if not self.bars_below and bar_count:
            height = max(height, int(round((0.6 if bar_count > 1 else 0.35) * size)))
        width, height = min(width, size), min(height, size)
        self.width = width + (width % 2)    # even sides: H.264 in yuv420p needs them
        self.height = height + (height % 2)
        # The scene is centred in what the bands leave free.
        free_w = self.width - self.right - self.pad
        free_h = self.height - self.top - self.bottom_band
        self.left = self.pad + 0.5 * (free_w - w * self.scale)
        self.bottom = self.bottom_band + 0.5 * (free_h - h * self.scale)

    def apply(self, view):
        view.ViewSize = [self.width, self.height]
        b, s = self.bounds, self.scale
        cx = b[0] + (0.5 * self.width - self.left) / s
        cy = b[2] + (0.5 * self.height - self.bottom) / s
        extent = max(b[1] - b[0], b[3] - b[2], 1e-9)
        view.CameraParallelProjection = 1
        view.CameraFocalPoint = [cx, cy, 0.0]
        view.CameraPosition = [cx, cy, 10.0 * extent]
        view.CameraViewUp = [0.0, 1.0, 0.0]
        view.CameraParallelScale = 0.5 * self.height / s

    def to_pixels(self, view, x, y):
        """World (x, y) to image pixels (origin top left, y down), through ParaView's camera."""
        ren = view.GetRenderer()
        ren.SetWorldPoint(x, y, 0.0, 1.0)
        ren.WorldToDisplay()
        dx, dy, _ = ren.GetDisplayPoint()
        return dx, self.height - dy

    def box_to_pixels(self, view, b):
        if b is None:
            return None
        x0, y0 = self.to_pixels(view, b[0], b[3])
        x1, y1 = self.to_pixels(view, b[1], b[2])
        return [round(x0, 2), round(y0, 2), round(x1, 2), round(y1, 2)]


def style_bar(bar, title, layout, slot):
    """A colour bar in the bar band: stacked vertical bars titled along their side at the
    scene's right, or horizontal bars side by side, titled above, below the scene."""
    f = layout.font / 22.0
    W, H = float(layout.width), float(layout.height)
    slots = max(1, layout.bar_count)
    bar.Title = title
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = INK
    bar.TitleFontSize = layout.font
    bar.LabelFontSize = layout.font - 2
    bar.TitleBold = 0
    bar.HorizontalTitle = 0
    bar.AutomaticLabelFormat = 0
    bar.LabelFormat = "%.3g"
    bar.RangeLabelFormat = "%.3g"
    bar.AddRangeLabels = 1
    bar.ScalarBarThickness = int(round(16 * f))
    bar.WindowLocation = "Any Location"
    if layout.bars_below:
        bar.Orientation = "Horizontal"
        band_w = (W - 2 * layout.pad) / W
        bar.ScalarBarLength = max(0.15, min(band_w / slots - 0.08, 0.6))
        x0 = layout.pad / W + slot * band_w / slots
        bar.Position = [x0 + 0.5 * (band_w / slots - bar.ScalarBarLength),
                        layout.pad / H]
    else:
        bar.Orientation = "Vertical"
        band_h = (H - layout.top - layout.pad) / H
        bar.ScalarBarLength = max(0.15, min(band_h / slots - 0.06, 0.6))
        x = (W - layout.right + layout.pad) / W
        y_top = 1.0 - layout.top / H
        bar.Position = [x, y_top - slot * (band_h / slots) - 0.03 - bar.ScalarBarLength]


def lut_from(lut, stops):
    pts = []
    for x, rgb in stops:
        pts += [x] + list(rgb)
    lut.RGBPoints = pts
    lut.ColorSpace = "Lab"


def main(argv):
    args = parse_args(argv)
    headless = bool(args.png or args.movie)
    info = read_run_info(args.run_dir)
    labels = units(info)

    view = CreateView("RenderView")
    SetActiveView(view)
    view.OrientationAxesVisibility = 0
    view.UseColorPaletteForBackground = 0
    view.Background = [1.0, 1.0, 1.0]

    grains = open_pvd(args.run_dir, "grains", required=True)
    tv = grains.TimestepValues  # a list, or a bare float when there is a single step
    times = [float(t) for t in tv] if hasattr(tv, "__len__") else [float(tv or 0.0)]
    times = times or [0.0]
    shown_times = times[-args.frames:] if (headless and args.frames) else times
    steps = pvd_steps(args.run_dir, "grains")
    view.ViewTime = shown_times[-1]
    box = open_pvd(args.run_dir, "box")

    bounds, stroke_bounds = scene_bounds(box, grains, info, times, shown_times)
    if bounds is None:
        sys.exit("view_run.py: %s has no grains" % os.path.join(args.run_dir, "grains.pvd"))

    def label_text(t):
        parts = []
        step = steps.get(t)
        if step is None:  # timesteps are parsed from the same text; allow rounding
            near = [s for tt, s in steps.items() if abs(tt - t) <= 1e-9 * max(1.0, abs(t))]
            step = near[0] if near else None
        if step is not None:
            parts.append("step %d" % step)
        parts.append("t = %.2f" % t)
        c = cycles(info, t)
        if c is not None:
            parts.append("cycle %.2f" % c if c >= 0 else "before shaking")
        return "   ".join(parts)

    has_type = "type" in grains.PointData.keys()
    has_intruder = has_type and any(grain_state(grains, t)[1] is not None for t in shown_times)
    label_chars = max(len(label_text(t)) for t in shown_times)
    layout = Layout(bounds, args.size, 2 if args.contacts else 1, label_chars,
                    len(INTRUDER_KEY) if has_intruder else 0)
    view.ViewSize = [layout.width, layout.height]

    # A sphere of radius 1 scaled by `radius` has the grain's true size (ParaView's default
    # glyph sphere has radius 0.5); seen down -z its silhouette is the grain's disk. The
    # intruder (type 1) is split off and drawn in its own colour.
    # 3D (spheres): seen down -z the front spheres would hide the bed; the view is a cut through
    # the middle of the box: the spheres whose centres lie behind the mid-depth plane, and the
    # intruder (which starts on it) whole.
    source = grains
    if info["dimension"] == 3 and info["depth"] > 0:
        source = Clip(registrationName="cut_at_mid_depth", Input=grains)
        source.ClipType = "Plane"
        source.ClipType.Origin = [0.0, 0.0, 0.5 * info["depth"]]
        source.ClipType.Normal = [0.0, 0.0, 1.0]
        source.Invert = 1  # keep z below the plane
    plain = source
    if has_type:
        plain = Threshold(registrationName="grains_only", Input=source)
        plain.Scalars = ["POINTS", "type"]
        plain.LowerThreshold = plain.UpperThreshold = 0
        plain.ThresholdMethod = "Between"
        plain.AllScalars = 1
    disks = Glyph(registrationName="disks", Input=plain, GlyphType="Sphere")
    disks.GlyphType.Radius = 1.0
    disks.GlyphType.ThetaResolution = 24
    disks.GlyphType.PhiResolution = 6
    disks.ScaleArray = ["POINTS", "radius"]
    disks.ScaleFactor = 1.0
    disks.OrientationArray = ["POINTS", "No orientation array"]
    disks.GlyphMode = "All Points"
    shown = Show(disks, view)
    shown.Ambient, shown.Diffuse = 0.35, 0.7  # lighter shading: the map's colours stay legible
    ColorBy(shown, ("POINTS", "velocity", "Magnitude"))
    lut = GetColorTransferFunction("velocity")
    lut_from(lut, GRAIN_MAP)
    # From 0: a speed (or a force) is >= 0, and the data's least value only clutters the bar.
    vrange = args.vrange or (0.0, array_range(grains, "POINTS", "velocity", shown_times)[1])
    lut.RescaleTransferFunction(vrange[0], vrange[1])
    lut.AutomaticRescaleRangeMode = "Never"
    shown.SetScalarBarVisibility(view, True)
    style_bar(GetScalarBar(lut, view), labels["speed"], layout, 0)

    if has_intruder:
        # (Not cut: it is centred on the mid-depth plane, and the spheres left in front of the
        # cut reach at most one small radius in front of it.)
        intruder = Threshold(registrationName="intruder", Input=grains)
        intruder.Scalars = ["POINTS", "type"]
        intruder.LowerThreshold = intruder.UpperThreshold = 1
        intruder.ThresholdMethod = "Between"
        intruder.AllScalars = 1
        big = Glyph(registrationName="intruder_disk", Input=intruder, GlyphType="Sphere")
        big.GlyphType.Radius = 1.0
        big.GlyphType.ThetaResolution = 64
        big.GlyphType.PhiResolution = 12
        big.ScaleArray = ["POINTS", "radius"]
        big.ScaleFactor = 1.0
        big.OrientationArray = ["POINTS", "No orientation array"]
        big.GlyphMode = "All Points"
        big_shown = Show(big, view)
        big_shown.ColorArrayName = ["POINTS", ""]
        big_shown.AmbientColor = big_shown.DiffuseColor = list(INTRUDER_RGB)
        big_shown.Ambient, big_shown.Diffuse = 0.35, 0.7

    if box is not None:
        box_shown = Show(box, view)
        box_shown.ColorArrayName = ["POINTS", ""]
        box_shown.AmbientColor = box_shown.DiffuseColor = INK
        box_shown.LineWidth = max(1.0, round(2.0 * layout.font / 22.0))

    if args.contacts:
        contacts = open_pvd(args.run_dir, "contacts", required=True)
        rmin, rmax = float("inf"), 0.0
        for t in shown_times:
            grains.UpdatePipeline(t)
            lo, hi = grains.PointData["radius"].GetRange()
            rmin, rmax = min(rmin, lo), max(rmax, hi)
        # Lifted above the spheres (z > max radius) so the chains are not hidden by the grains;
        # thin, so that they do not hide the grains either.
        chains = contacts
        lift_z = 1.05 * rmax
        if info["dimension"] == 3 and info["depth"] > 0:
            # 3D: the contacts of the slab one diameter deep behind the cut, flattened onto a
            # plane in front of it.
            mid = 0.5 * info["depth"]
            behind = Clip(registrationName="contacts_behind_cut", Input=contacts)
            behind.ClipType = "Plane"
            behind.ClipType.Origin = [0.0, 0.0, mid]
            behind.ClipType.Normal = [0.0, 0.0, 1.0]
            behind.Invert = 1
            chains = Clip(registrationName="contacts_slab", Input=behind)
            chains.ClipType = "Plane"
            chains.ClipType.Origin = [0.0, 0.0, mid - 2.0 * rmax]
            chains.ClipType.Normal = [0.0, 0.0, 1.0]
            chains.Invert = 0
            lift_z = mid + 1.05 * rmax
        lifted = Transform(registrationName="lifted_contacts", Input=chains)
        lifted.Transform = "Transform"
        if info["dimension"] == 3:
            lifted.Transform.Scale = [1.0, 1.0, 0.0]
        lifted.Transform.Translate = [0.0, 0.0, lift_z]
        tubes = Tube(registrationName="force_chains", Input=lifted)
        tubes.Radius = max(0.1 * rmin, 0.9 / layout.scale)  # >= ~2 px wide
        tubes.NumberofSides = 8
        tubes_shown = Show(tubes, view)
        ColorBy(tubes_shown, ("CELLS", "normal_force"))
        force_lut = GetColorTransferFunction("normal_force")
        lut_from(force_lut, CONTACT_MAP)
        fmax = array_range(contacts, "CELLS", "normal_force", shown_times)[1]
        # Grain-wall contacts (wall_contacts.pvd, points at the contact) as small disks in the
        # same greys, on top of the grains.
        walls = open_pvd(args.run_dir, "wall_contacts")
        if walls is not None:
            fmax = max(fmax, array_range(walls, "POINTS", "normal_force", shown_times)[1])
            lifted_walls = Transform(registrationName="lifted_wall_contacts", Input=walls)
            lifted_walls.Transform = "Transform"
            lifted_walls.Transform.Translate = [0.0, 0.0, lift_z + 0.05 * rmax]
            dots = Glyph(registrationName="wall_contact_dots", Input=lifted_walls,
                         GlyphType="Sphere")
            dots.GlyphType.Radius = max(0.3 * rmin, 2.0 / layout.scale)
            dots.ScaleArray = ["POINTS", "No scale array"]
            dots.ScaleFactor = 1.0
            dots.OrientationArray = ["POINTS", "No orientation array"]
            dots.GlyphMode = "All Points"
            dots_shown = Show(dots, view)
            ColorBy(dots_shown, ("POINTS", "normal_force"))
        force_lut.RescaleTransferFunction(0.0, fmax)
        force_lut.AutomaticRescaleRangeMode = "Never"
        tubes_shown.SetScalarBarVisibility(view, True)
        style_bar(GetScalarBar(force_lut, view), labels["force"], layout, 1)

    # Headless, the label is set per frame (with the step from the file name); interactive,
    # a Python annotation follows the time slider (the step then is t / dt).
    if headless:
        label = Text(registrationName="time_label")
    else:
        label = PythonAnnotation(registrationName="time_label", Input=grains)
        label.Expression = label_expression(info)
    label_shown = Show(label, view)
    label_shown.WindowLocation = "Upper Left Corner"
    label_shown.FontSize = layout.font
    label_shown.Color = INK
    if has_intruder:
        key = Text(registrationName="intruder_key", Text=INTRUDER_KEY)
        key_shown = Show(key, view)
        if layout.key_below:  # on the label's second line
            key_shown.WindowLocation = "Any Location"
            key_shown.Position = [layout.pad / float(layout.width),
                                  1.0 - (layout.top - 0.3 * layout.pad) / float(layout.height)]
        else:
            key_shown.WindowLocation = "Upper Right Corner"
        key_shown.FontSize = layout.font
        key_shown.Color = list(INTRUDER_RGB)
        key_shown.Bold = 1

    # Render once before placing the camera: ParaView resets the camera on a view's first
    # render, which would undo the framing.
    if headless:
        label.Text = label_text(shown_times[-1])
    Render(view)
    layout.apply(view)

    if headless:
        out_dir = args.png or tempfile.mkdtemp(prefix="view_run_frames.")
        os.makedirs(out_dir, exist_ok=True)
        first = len(times) - len(shown_times)
        for k, t in enumerate(shown_times):
            view.ViewTime = t
            label.Text = label_text(t)
            Render(view)
            name = os.path.join(out_dir, "frame_%05d" % (first + k))
            SaveScreenshot(name + ".png", view, ImageResolution=[layout.width, layout.height])
            if args.png:
                write_sidecar(name + ".json", view, layout, grains, box, stroke_bounds, t,
                              cycles(info, t), steps.get(t))
        if args.movie:
            status = write_movie(out_dir, first, args.movie, args.fps)
            if not args.png:
                shutil.rmtree(out_dir, ignore_errors=True)
            if status:
                return status
        return 0

    Render(view)
    try:
        from paraview.simple import Interact
        Interact(view)
    except Exception:  # e.g. pvbatch, which has no interactor
        pass
    return 0


def write_sidecar(path, view, layout, grains, box, stroke_bounds, t, cycle, step):
    """Projected (pixel) extents of what frame t shows, for tests and scripts."""
    gb, intruder, _ = grain_state(grains, t)
    box_now = None
    if box is not None:
        box.UpdatePipeline(t)
        b = box.GetDataInformation().GetBounds()
        box_now = list(b[:4]) if b[0] <= b[1] else None
    out = {"time": t, "step": step, "cycle": cycle, "image": [layout.width, layout.height],
           "grains_px": layout.box_to_pixels(view, gb),
           "box_px": layout.box_to_pixels(view, box_now),
           "stroke_px": layout.box_to_pixels(view, stroke_bounds),
           "intruder": None, "intruder_rgb": list(INTRUDER_RGB)}
    if intruder is not None:
        cx, cy = layout.to_pixels(view, intruder[0], intruder[1])
        ex, _ = layout.to_pixels(view, intruder[0] + intruder[2], intruder[1])
        out["intruder"] = {"centre_px": [round(cx, 2), round(cy, 2)],
                           "radius_px": round(ex - cx, 2)}
    with open(path, "w") as f:
        json.dump(out, f)
        f.write("\n")


def write_movie(frame_dir, first, out, fps):
    """The frames frame_%05d.png from number `first` on, as an MP4, GIF or APNG via ffmpeg."""
    ext = os.path.splitext(out)[1].lower()
    cmd = [MOVIE_TOOL, "-hide_banner", "-loglevel", "error", "-y", "-framerate", "%g" % fps,
           "-start_number", str(first), "-i", os.path.join(frame_dir, "frame_%05d.png")]
    if ext == ".mp4":
        cmd += ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "20", "-movflags", "+faststart"]
    elif ext == ".gif":
        cmd += ["-vf", "split[a][b];[a]palettegen=reserve_transparent=0[p];[b][p]paletteuse",
                "-loop", "0"]
    else:
        cmd += ["-plays", "0", "-f", "apng"]
    out_parent = os.path.dirname(os.path.abspath(out))
    os.makedirs(out_parent, exist_ok=True)
    result = subprocess.run(cmd + [out], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    if result.returncode != 0:
        msg = (result.stderr.strip().splitlines() or ["exit %d" % result.returncode])[-1]
        print("view_run.py: ffmpeg could not write %s: %s" % (out, msg), file=sys.stderr)
        return 1
    print("view_run.py: wrote %s (ffmpeg)" % out)
    return 0


if __name__ == "__main__":
    # pvbatch 5.11 segfaults when SystemExit is raised after rendering: return normally on
    # success and leave with os._exit on failure.
    try:
        status = main(sys.argv[1:])
    except SystemExit as e:
        if e.code is not None and not isinstance(e.code, int):
            print(e.code, file=sys.stderr)
        status = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    if status:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
