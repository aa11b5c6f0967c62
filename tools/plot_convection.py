#!/usr/bin/python3
"""Quiver plots of the convection field (convection.csv) of one or more grainflow runs.

    tools/plot_convection.py RUN_DIR [RUN_DIR ...] --out convection.png [--min-fraction 0.1]

convection.csv (written when [observe] convection_nx > 0) holds, per cell of a grid fixed to
the box, the mean velocity of the grains (intruder excluded) in the frame of the box,
accumulated over the shaking (every observe.convection_every steps, or only near
observe.convection_phase). The samples are grain-visits, so the mean is flux-weighted: over
whole cycles it is the net transport, and a net flow up one column must come down another.

One panel per run, side by side with a common arrow scale, titled with the run's Gamma and
wall friction (from sweep_params.json or the config, and summary.json) and the number of
cycles. The grey background is the number of samples (where the bed is); cells with fewer
than --min-fraction of the largest count are masked. Arrows and colours are scaled to the
90 % quantile of the cell speeds (--scale-quantile); faster cells (near the surface, visited
mostly in flight) get capped arrows. Axes are in mean grain diameters (from
final_state.csv), the height measured from the floor. The intruder's final position is drawn
as a dashed circle.

It also prints, per run, the sample-weighted mean vertical velocity in the outer column at
each wall and in the central columns (the signature of the wall-driven convection roll: up
in the centre, down along the walls); --json writes the same numbers to a file.

Needs matplotlib (Debian: python3-matplotlib, hence /usr/bin/python3).
"""

import argparse
import csv
import json
import math
import os
import sys

from run_files import load_config, overrides_dict, read_json


def run_info(d):
    """Gamma, wall friction, cycles, mean diameter, intruder (x, height, r) of a run directory."""
    summary = read_json(os.path.join(d, "summary.json")) or {}
    params = read_json(os.path.join(d, "sweep_params.json")) or {}
    over = overrides_dict(params.get("overrides", []))
    cfg = load_config(params.get("config") or summary.get("config"))

    def get(key, default=None):
        if key in over:
            return over[key]
        sec, _, name = key.partition(".")
        return (cfg.get(sec) or {}).get(name, default)

    shaking = summary.get("shaking") or {}
    gamma = shaking.get("gamma", get("shaking.gamma"))
    friction = float(get("walls.friction", get("material.friction", 0.5)))
    period, dt = shaking.get("period"), summary.get("dt")
    cycles = None
    if period and dt and summary.get("simulated_time") is not None:
        t0 = float(get("shaking.start_time", 0.0) or 0.0) + float(get("shaking.start_steps", 0) or 0) * dt
        cycles = (summary["simulated_time"] - t0) / period
    diameter, intruder = 2.0, None
    try:
        with open(os.path.join(d, "final_state.csv"), newline="", encoding="utf-8") as f:
            rows = [(float(r["x"]), float(r["y"]), float(r["radius"])) for r in csv.DictReader(f)]
        if rows:
            radii = sorted(r[2] for r in rows)
            median = radii[len(radii) // 2]
            grains = [r for r in radii if r <= 2.0 * median]
            diameter = 2.0 * sum(grains) / len(grains)
            big = max(rows, key=lambda r: r[2])
            if big[2] > 2.0 * median:
                floor = 0.0
                try:
                    with open(os.path.join(d, "trace.csv"), newline="", encoding="utf-8") as f:
                        last = None
                        for last in csv.DictReader(line for line in f if not line.startswith("#")):
                            pass
                    if last:
                        floor = float(last["floor_y"])
                except (OSError, KeyError, ValueError):
                    pass
                intruder = (big[0], big[1] - floor, big[2])
    except (OSError, KeyError, ValueError):
        pass
    return {"gamma": gamma, "friction": friction, "cycles": cycles, "diameter": diameter, "intruder": intruder,
            "status": summary.get("status")}


def read_field(path):
    cells = []
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            cells.append({k: float(r[k]) for k in ("ix", "iy", "x", "y", "vx", "vy", "samples")})
    nx = int(max(c["ix"] for c in cells)) + 1
    ny = int(max(c["iy"] for c in cells)) + 1
    return cells, nx, ny


def column_profile(cells, nx, threshold):
    """Sample-weighted mean vy per column over cells with enough samples."""
    num, den = [0.0] * nx, [0.0] * nx
    for c in cells:
        if c["samples"] >= threshold and c["samples"] > 0:
            i = int(c["ix"])
            num[i] += c["vy"] * c["samples"]
            den[i] += c["samples"]
    return [n / d if d > 0 else float("nan") for n, d in zip(num, den)]


def signature(profile):
    """Mean vy of the outer column at each wall and of the central third of the columns."""
    nx = len(profile)
    lo, hi = nx // 3, nx - nx // 3
    centre = [v for v in profile[lo:hi] if not math.isnan(v)]
    return {
        "left_wall_vy": profile[0],
        "right_wall_vy": profile[-1],
        "centre_vy": sum(centre) / len(centre) if centre else float("nan"),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="run directories holding convection.csv")
    ap.add_argument("--out", required=True, help="output PNG")
    ap.add_argument("--min-fraction", type=float, default=0.1,
                    help="mask cells with fewer samples than this fraction of the largest count (default 0.1)")
    ap.add_argument("--scale-quantile", type=float, default=0.9,
                    help="arrows and colours are scaled to this quantile of the cell speeds (default 0.9); "
                         "longer arrows are capped at 1.2 cells, their colour still shows the speed")
    ap.add_argument("--labels", nargs="*", help="panel titles (default: from the parameters)")
    ap.add_argument("--json", help="write the wall/centre vertical velocities to this file")
    ap.add_argument("--dpi", type=int, default=100)
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle
    import numpy as np

    panels = []
    for d in args.runs:
        path = os.path.join(d, "convection.csv")
        if not os.path.isfile(path):
            print(f"plot_convection: {path}: missing (run with [observe] convection_nx > 0)", file=sys.stderr)
            return 2
        cells, nx, ny = read_field(path)
        panels.append({"dir": d, "cells": cells, "nx": nx, "ny": ny, "info": run_info(d)})

    # Common arrow scale: the --scale-quantile of the speeds of the unmasked cells of all panels
    # (the sparse cells near the surface, visited only in flight, are much faster than the bed).
    speeds = []
    for p in panels:
        cmax = max(c["samples"] for c in p["cells"])
        p["threshold"] = max(args.min_fraction * cmax, 1.0)
        speeds += [math.hypot(c["vx"], c["vy"]) for c in p["cells"] if c["samples"] >= p["threshold"]]
    speeds.sort()
    vmax = speeds[min(len(speeds) - 1, int(args.scale_quantile * len(speeds)))] if speeds else 1.0
    vmax = vmax or 1.0

    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 0.6, 5.6), squeeze=False)
    report = []
    for k, (ax, p) in enumerate(zip(axes[0], panels)):
        info, cells, nx, ny = p["info"], p["cells"], p["nx"], p["ny"]
        dia = info["diameter"]
        xs = sorted({c["x"] for c in cells})
        ys = sorted({c["y"] for c in cells})
        dx = (xs[1] - xs[0]) if len(xs) > 1 else 1.0
        dy = (ys[1] - ys[0]) if len(ys) > 1 else 1.0
        count = np.zeros((ny, nx))
        vx = np.full((ny, nx), np.nan)
        vy = np.full((ny, nx), np.nan)
        for c in cells:
            i, j = int(c["ix"]), int(c["iy"])
            count[j, i] = c["samples"]
            if c["samples"] >= p["threshold"] and c["samples"] > 0:
                vx[j, i], vy[j, i] = c["vx"], c["vy"]
        width, height = nx * dx / dia, ny * dy / dia
        ax.imshow(count / max(count.max(), 1.0), origin="lower", extent=(0, width, 0, height), cmap="Greys",
                  vmin=0, vmax=2.5, aspect="equal", interpolation="nearest")
        X, Y = np.meshgrid(np.array(xs) / dia, np.array(ys) / dia)
        speed = np.hypot(vx, vy)
        arrow = 0.9 * min(dx, dy) / dia  # an arrow of speed vmax spans 0.9 of a cell
        cap = np.where(speed > (1.2 / 0.9) * vmax, (1.2 / 0.9) * vmax / np.where(speed > 0, speed, 1.0), 1.0)
        q = ax.quiver(X, Y, vx * cap, vy * cap, np.minimum(speed, vmax), cmap="plasma", clim=(0, vmax), angles="xy",
                      scale_units="xy", scale=vmax / arrow, width=0.006, pivot="middle")
        if info["intruder"]:
            x, h, r = info["intruder"]
            ax.add_patch(Circle((x / dia, h / dia), r / dia, fill=False, ls="--", lw=1.0, color="tab:blue"))
        occupied = np.where(count.max(axis=1) >= p["threshold"])[0]
        top = (occupied.max() + 1.5) * dy / dia if len(occupied) else height
        ax.set_xlim(0, width)
        ax.set_ylim(0, min(height, top))
        ax.set_xlabel("x (grain diameters)")
        if k == 0:
            ax.set_ylabel("height above the floor (grain diameters)")
        if args.labels and k < len(args.labels):
            title = args.labels[k]
        else:
            g = info["gamma"]
            mu = info["friction"]
            walls = f"frictional walls (μ_wall = {mu:g})" if mu > 0 else "frictionless walls"
            title = f"Γ = {g:g}, {walls}" if g is not None else walls
            if info["cycles"] is not None:
                title += f"\n{info['cycles']:.0f} cycles"
        ax.set_title(title, fontsize=10)
        sig = signature(column_profile(cells, nx, p["threshold"]))
        sig.update(run=p["dir"], gamma=info["gamma"], wall_friction=info["friction"], cycles=info["cycles"],
                   max_speed=float(np.nanmax(speed)) if np.isfinite(speed).any() else None)
        report.append(sig)
        print(f"plot_convection: {p['dir']}: mean vy at the left wall {sig['left_wall_vy']:+.4g}, "
              f"right wall {sig['right_wall_vy']:+.4g}, centre {sig['centre_vy']:+.4g} (box units / time)")
    cb = fig.colorbar(q, ax=axes[0].tolist(), shrink=0.8, pad=0.02, extend="max")
    cb.set_label("mean speed in the box frame (length / time)")
    fig.savefig(args.out, dpi=args.dpi, bbox_inches="tight")
    plt.close(fig)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    print(f"plot_convection: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
