#!/usr/bin/env pvpython
# Shows a grainflow run (RUN_DIR/grains.pvd, box.pvd, contacts.pvd) in ParaView: grains as disks
# of their true radius coloured by |velocity|; with --png renders frames headless and exits.
"""Usage: pvpython view_run.py RUN_DIR [--contacts] [--png OUTDIR [--frames K]]
                               [--size PX] [--vrange MIN MAX]
Headless: xvfb-run -a pvbatch view_run.py RUN_DIR --png OUTDIR"""
import argparse
import os
import sys

from paraview.simple import (ColorBy, CreateView, GetColorTransferFunction, GetScalarBar,
                             Glyph, PVDReader, Render, SaveScreenshot, SetActiveView, Show,
                             Transform, Tube)


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run_dir")
    p.add_argument("--contacts", action="store_true", help="show contacts.pvd as force tubes")
    p.add_argument("--png", metavar="OUTDIR", help="render OUTDIR/frame_%%05d.png and exit")
    p.add_argument("--frames", type=int, metavar="K", help="with --png: only the last K steps")
    p.add_argument("--size", type=int, default=800, help="image size in pixels (square)")
    p.add_argument("--vrange", type=float, nargs=2, metavar=("MIN", "MAX"),
                   help="|velocity| colour range (default: range over the shown steps)")
    return p.parse_args(argv)


def open_pvd(run_dir, name, required=False):
    path = os.path.join(run_dir, name + ".pvd")
    if not os.path.exists(path):
        if required:
            sys.exit("view_run.py: no " + path)
        return None
    return PVDReader(registrationName=name, FileName=path)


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


def fit_camera_2d(view, bounds, margin=0.03):
    """Parallel projection looking down -z, fitted to bounds (xmin, xmax, ymin, ymax, ...)."""
    cx, cy = 0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3])
    w, h = bounds[1] - bounds[0], bounds[3] - bounds[2]
    aspect = float(view.ViewSize[0]) / float(view.ViewSize[1])
    view.CameraParallelProjection = 1
    view.CameraFocalPoint = [cx, cy, 0.0]
    view.CameraPosition = [cx, cy, 10.0 * max(w, h, 1e-12)]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    view.CameraParallelScale = 0.5 * max(h, w / aspect) * (1.0 + 2.0 * margin)


def main(argv):
    args = parse_args(argv)
    view = CreateView("RenderView")
    SetActiveView(view)
    view.ViewSize = [args.size, args.size]
    view.OrientationAxesVisibility = 0
    view.UseColorPaletteForBackground = 0
    view.Background = [1.0, 1.0, 1.0]

    grains = open_pvd(args.run_dir, "grains", required=True)
    tv = grains.TimestepValues  # a list, or a bare float when there is a single step
    times = [float(t) for t in tv] if hasattr(tv, "__len__") else [float(tv or 0.0)]
    times = times or [0.0]
    shown_times = times[-args.frames:] if (args.png and args.frames) else times
    view.ViewTime = shown_times[-1]

    # A sphere of radius 1 scaled by `radius` has the grain's true size (ParaView's default
    # glyph sphere has radius 0.5); seen down -z its silhouette is the grain's disk.
    disks = Glyph(registrationName="disks", Input=grains, GlyphType="Sphere")
    disks.GlyphType.Radius = 1.0
    disks.GlyphType.ThetaResolution = 24
    disks.GlyphType.PhiResolution = 6
    disks.ScaleArray = ["POINTS", "radius"]
    disks.ScaleFactor = 1.0
    disks.OrientationArray = ["POINTS", "No orientation array"]
    disks.GlyphMode = "All Points"
    shown = Show(disks, view)
    ColorBy(shown, ("POINTS", "velocity", "Magnitude"))
    lut = GetColorTransferFunction("velocity")
    vrange = args.vrange or array_range(grains, "POINTS", "velocity", shown_times)
    lut.RescaleTransferFunction(vrange[0], vrange[1])
    lut.AutomaticRescaleRangeMode = "Never"
    shown.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]

    box = open_pvd(args.run_dir, "box")
    if box is not None:
        box_shown = Show(box, view)
        box_shown.ColorArrayName = ["POINTS", ""]
        box_shown.AmbientColor = box_shown.DiffuseColor = [0.0, 0.0, 0.0]
        box_shown.LineWidth = 2.0

    if args.contacts:
        contacts = open_pvd(args.run_dir, "contacts", required=True)
        grains.UpdatePipeline(shown_times[-1])
        rmin, rmax = grains.PointData["radius"].GetRange()
        # Lifted above the spheres (z > max radius) so the chains are not hidden by the grains.
        lifted = Transform(registrationName="lifted_contacts", Input=contacts)
        lifted.Transform = "Transform"
        lifted.Transform.Translate = [0.0, 0.0, 1.05 * rmax]
        tubes = Tube(registrationName="force_chains", Input=lifted)
        tubes.Radius = 0.2 * rmin
        tubes.NumberofSides = 8
        tubes_shown = Show(tubes, view)
        ColorBy(tubes_shown, ("CELLS", "normal_force"))
        force_lut = GetColorTransferFunction("normal_force")
        force_lut.ApplyPreset("Inferno (matplotlib)", True)
        force_lut.RescaleTransferFunction(*array_range(contacts, "CELLS", "normal_force",
                                                       shown_times))
        force_lut.AutomaticRescaleRangeMode = "Never"
        tubes_shown.SetScalarBarVisibility(view, True)
        force_bar = GetScalarBar(force_lut, view)
        force_bar.TitleColor = force_bar.LabelColor = [0.0, 0.0, 0.0]
        force_bar.WindowLocation = "Upper Right Corner"

    # Fit once (to the box when there is one) so that the shaking of the box stays visible.
    fit_source = box if box is not None else disks
    fit_source.UpdatePipeline(times[0])
    fit_camera_2d(view, fit_source.GetDataInformation().GetBounds())

    if args.png:
        os.makedirs(args.png, exist_ok=True)
        first = len(times) - len(shown_times)
        for k, t in enumerate(shown_times):
            view.ViewTime = t
            Render(view)
            SaveScreenshot(os.path.join(args.png, "frame_%05d.png" % (first + k)), view,
                           ImageResolution=[args.size, args.size])
        return 0

    Render(view)
    try:
        from paraview.simple import Interact
        Interact(view)
    except Exception:  # e.g. pvbatch, which has no interactor
        pass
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
