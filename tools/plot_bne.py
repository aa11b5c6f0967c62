#!/usr/bin/python3
"""Print-size figures of a Brazil-nut study: ensemble means over seeds, per Gamma and wall type.

    tools/plot_bne.py STUDY_DIR [--out OUTDIR]
    tools/plot_bne.py --variant DIR:LABEL:WALLS [--variant ...] --out OUTDIR
        [--title TEXT] [--gammas 1.0,1.2,1.5] [--dpi 300] [--allow-partial]

The first form reads STUDY_DIR/study.json ({"variants": {name: {"walls", "kn", "dir"}}}, dir
relative to STUDY_DIR) and writes to STUDY_DIR/figures unless --out is given; the second takes
the sweep directories (tools/sweep.py output) directly, WALLS = frictional | frictionless
(LABEL and WALLS may be left empty: DIR::frictional; see tools/bne_ensemble.py). The runs are
combined by tools/bne_ensemble.py (its docstring has the rules: which runs count, the
stationary height, the stopped rule, the rise time, the wall layer). One panel (or row) per
sweep directory, frictional walls first. OUTDIR gets:

  fig5.png        85 mm wide (one column), the wall types stacked: ensemble-mean intruder height above the floor (d) against
                  shaking cycles, one line per Gamma, band = ±1 standard error over the seeds.
  fig5_depth.png  the same for the intruder's depth below the surface (d).
  rise.png        rise time (cycles) and final height (mean over the last 20 % of the cycles,
                  d) against Gamma, one series per sweep directory, error bars = ±1 SE; a star
                  marks a point where most seeds were still rising (markers and line styles
                  differ, so the series stay apart in greyscale).
  convection.png  the seed-combined field (--field) for a few Gammas (--gammas, default 1.0,
                  1.2, 1.5 where present), one row per sweep directory: arrows = mean grain
                  displacement per cycle, coloured by speed on ONE colour scale for all panels
                  (d / cycle; length / time if the period is unknown), arrows averaged
                  (sample-weighted) over blocks of bins so they are at least --arrow-mm apart;
                  grey = where the bed is (grain samples, darker = more; blocks with fewer
                  than --min-fraction of a panel's largest count have no arrow); circle = the
                  intruder at its ensemble-mean final position. --field chooses the field:
                  strobe_field.csv (default: each grain's displacement from one strobe to
                  the next, at the fixed phase observe.strobe_phase, in the frame of the
                  bed's centre of mass, so that a bed still in flight at the strobe in some
                  cycles does not count its lift as transport) or convection.csv (the mean
                  grain velocity in the box frame over every sampled step, all phases).
                  A block with fewer than --min-fraction (0.5 for strobe_field) of the
                  panel's largest sample count has no arrow: above the surface only grains
                  in flight at a strobe are binned.
  ensemble.md     the tables of tools/bne_ensemble.py; ensemble.json everything it computes.

Text is 9 pt or more at the printed size; the Gamma colours are the Okabe-Ito colour-blind-
safe palette. Exit status 0, 1 when no run could be used, 2 on a usage error.

Needs numpy and matplotlib (Debian: python3-matplotlib, hence /usr/bin/python3).
"""

import argparse
import json
import math
import os
import sys
import warnings

sys.dont_write_bytecode = True  # no __pycache__ in the source tree

import bne_ensemble as ens  # noqa: E402
from run_files import read_json  # noqa: E402

MM = 1 / 25.4  # inch
OKABE_ITO = ["#000000", "#0072B2", "#56B4E9", "#009E73", "#E69F00", "#D55E00", "#CC79A7", "#F0E442"]
SERIES_STYLE = [  # (colour, marker, filled, line style) per sweep directory in rise.png
    ("#0072B2", "o", True, "-"), ("#D55E00", "s", False, "--"), ("#009E73", "^", True, ":"),
    ("#CC79A7", "D", False, "-.")]


def study_specs(study_dir):
    study = read_json(os.path.join(study_dir, "study.json"))
    if not isinstance(study, dict) or not isinstance(study.get("variants"), dict) or not study["variants"]:
        raise ValueError(f"{study_dir}/study.json: missing or without variants")
    specs = []
    for name, v in study["variants"].items():
        walls = v.get("walls")
        if walls not in ens.WALL_TYPES:
            raise ValueError(f"{study_dir}/study.json: variant {name}: walls must be frictional or frictionless")
        d = os.path.join(study_dir, v.get("dir") or name)
        if not os.path.isdir(d):
            raise ValueError(f"{study_dir}/study.json: variant {name}: no directory {d}")
        specs.append((d, name, walls))
    return specs


def ordered(results):
    return sorted(results, key=lambda v: ens.WALL_TYPES.index(v["walls"]))  # stable: given order within


def panel_title(v, results):
    same = [w for w in results if w["walls"] == v["walls"]]
    t = f"{v['walls']} side walls"
    return t + (f"\n({v['label']})" if len(same) > 1 else "")


def gamma_colours(results):
    gammas = sorted({g["gamma"] for v in results for g in v["groups"] if isinstance(g["gamma"], (int, float))})
    palette = OKABE_ITO[:7] if len(gammas) <= 7 else OKABE_ITO
    return {g: palette[i % len(palette)] for i, g in enumerate(gammas)}


def setup_matplotlib():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({
        "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "xtick.labelsize": 9, "ytick.labelsize": 9,
        "legend.fontsize": 9, "legend.title_fontsize": 9, "figure.titlesize": 10, "axes.linewidth": 0.8,
        "lines.linewidth": 1.3, "savefig.dpi": 300})
    return plt


def plot_series(plt, results, column, ylabel, path, title, dpi):
    import numpy as np

    colours = gamma_colours(results)
    n = len(results)
    # One column of print (85 mm), the wall types stacked: 9 pt text at the printed size.
    fig, axes = plt.subplots(n, 1, figsize=(85 * MM, (50 * n + 34) * MM), sharex=True, sharey=True, squeeze=False)
    axes = [[row[0] for row in axes]]
    handles = {}
    for k, (ax, v) in enumerate(zip(axes[0], results)):
        for g in v["groups"]:
            pc = g["per_cycle"]
            if not pc["cycle"]:
                continue
            c = np.asarray(pc["cycle"], dtype=float)
            mean, se = np.asarray(pc[column]["mean"]), np.asarray(pc[column]["se"])
            col = colours.get(g["gamma"], "0.4")
            (line,) = ax.plot(c, mean, color=col, lw=1.3)
            if np.isfinite(se).any():
                ax.fill_between(c, mean - se, mean + se, color=col, alpha=0.22, lw=0)
            handles.setdefault(g["gamma"], (line, g["label"]))
        ax.set_title(panel_title(v, results).replace("\n", " "))
        if k == n - 1:
            ax.set_xlabel("cycles")
        ax.set_xlim(left=0)
        ax.grid(alpha=0.25, lw=0.5)
        ax.set_ylabel(ylabel)
    keys = sorted(handles, key=lambda g: (not isinstance(g, (int, float)), g if isinstance(g, (int, float)) else 0))
    ncol = min(len(keys), 4)
    fig.legend([handles[k][0] for k in keys], [handles[k][1].replace("Γ = ", "") for k in keys], loc="lower center",
               ncol=ncol, frameon=False, bbox_to_anchor=(0.5, 0.0), handlelength=1.6, columnspacing=1.2,
               title="Γ (lines: mean over seeds, bands: ±1 standard error)")
    rows = math.ceil(len(keys) / max(ncol, 1)) + 1
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, (5.0 * rows + 2) / (50 * n + 34), 1, 1))
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_rise(plt, results, path, title, dpi):
    import numpy as np

    fig, axes = plt.subplots(2, 1, figsize=(85 * MM, 135 * MM), sharex=True, squeeze=False)
    ax_t, ax_h = axes[0][0], axes[1][0]
    all_g = sorted({g["gamma"] for v in results for g in v["groups"] if isinstance(g["gamma"], (int, float))})
    span = (all_g[-1] - all_g[0]) if len(all_g) > 1 else 1.0
    for i, v in enumerate(results):
        col, marker, filled, ls = SERIES_STYLE[i % len(SERIES_STYLE)]
        off = (i - (len(results) - 1) / 2) * 0.012 * span  # keep the error bars apart
        gs = [g for g in v["groups"] if isinstance(g["gamma"], (int, float))]
        x = np.array([g["gamma"] for g in gs], dtype=float) + off
        y = np.array([g["rise_time"]["mean"] for g in gs], dtype=float)
        e = np.array([g["rise_time"]["se"] for g in gs], dtype=float)
        e = np.where(np.isfinite(e), e, 0.0)
        with warnings.catch_warnings():  # NaN (no seed rose): a gap in the line, not a warning
            warnings.simplefilter("ignore", UserWarning)
            ax_t.errorbar(x, y, yerr=e, color=col, marker=marker, ms=5, mfc=col if filled else "white", mec=col,
                          mew=1.2, ls=ls, lw=1.1, capsize=2.5, elinewidth=0.9,
                          label=panel_title(v, results).replace("\n", " "))
        # (b): the final height (window mean) of every seed; a star over the points where fewer
        # than half of the seeds had stopped rising (the value is then a lower bound).
        hs = [[r["h_s"] for r in g["per_run"] if r.get("h_s") is not None] for g in gs]
        y = np.array([np.mean(h) if h else np.nan for h in hs], dtype=float)
        e = np.array([np.std(h, ddof=1) / np.sqrt(len(h)) if len(h) > 1 else 0.0 for h in hs], dtype=float)
        ax_h.errorbar(x, y, yerr=e, color=col, marker=marker, ms=5, mfc=col if filled else "white", mec=col,
                      mew=1.2, ls=ls, lw=1.1, capsize=2.5, elinewidth=0.9)
        rising = np.array([sum(1 for r in g["per_run"] if r.get("stopped")) < len(g["per_run"]) / 2 for g in gs])
        if rising.any():
            ax_h.plot(x[rising], y[rising] + e[rising] + 2.5, ls="none", marker="*", ms=6, color=col)
    ax_t.set_ylabel("rise time (cycles)")
    ax_h.set_ylabel("final intruder height\nabove floor (d)")
    for ax, letter in ((ax_t, "a"), (ax_h, "b")):
        if ax is ax_h:
            ax.set_xlabel("Γ")
        ax.grid(alpha=0.25, lw=0.5)
        ax.text(0.02, 0.97, f"({letter})", transform=ax.transAxes, va="top", ha="left", fontweight="bold")
        if all_g:
            ax.set_xticks(all_g)
            ax.set_xticklabels([ens.fmt_gamma(g) for g in all_g], rotation=0)
    ax_t.set_ylim(bottom=0)
    h, lab = ax_t.get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=1, frameon=False, bbox_to_anchor=(0.5, 0.0),
               title="mean ± 1 SE over seeds; (a) seeds that rose ≥ 1 d;\n(b) mean over the last 20 % of the cycles,\n"
                     "every seed (* = most seeds still rising:\na lower bound of the stationary height)")
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.26, 1, 1))
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def coarse(field, bx, by):
    """Sample-weighted block average of a field over bx x by bins: (xc, yc, vx, vy, samples) blocks."""
    import numpy as np

    ny, nx = field["samples"].shape
    xs, ys, vxs, vys, ss = [], [], [], [], []
    for j0 in range(0, ny, by):
        row = []
        for i0 in range(0, nx, bx):
            s = field["samples"][j0:j0 + by, i0:i0 + bx]
            tot = s.sum()
            vx = (s * field["vx"][j0:j0 + by, i0:i0 + bx]).sum() / tot if tot > 0 else 0.0
            vy = (s * field["vy"][j0:j0 + by, i0:i0 + bx]).sum() / tot if tot > 0 else 0.0
            row.append((field["x"][i0:i0 + bx].mean(), field["y"][j0:j0 + by].mean(), vx, vy, tot))
        xs.append([r[0] for r in row])
        ys.append([r[1] for r in row])
        vxs.append([r[2] for r in row])
        vys.append([r[3] for r in row])
        ss.append([r[4] for r in row])
    return tuple(np.array(a, dtype=float) for a in (xs, ys, vxs, vys, ss))


def pick_gammas(results, wanted):
    have = sorted({g["gamma"] for v in results for g in v["groups"]
                   if isinstance(g["gamma"], (int, float)) and g["field"] is not None})
    if wanted:
        chosen = [g for g in have if any(abs(g - w) < 1e-9 for w in wanted)]
        if chosen:
            return chosen
    if len(have) <= 3:
        return have
    return [have[0], have[len(have) // 2], have[-1]]


def plot_convection(plt, results, path, gammas, title, dpi, min_fraction, arrow_mm):
    import numpy as np
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    ncols, nrows = len(gammas), len(results)
    # Layout in mm at print size (174 mm wide): labels left, colour bar right, titles above.
    left, gap, cb_gap, cb_w, right = 21.0, 5.0, 4.0, 3.5, 17.0
    title_h, xlab_h, key_h, top_m, row_gap = 9.5, 10.0, 9.0, 2.0, 1.5
    panel_w = (174 - left - right - cb_w - cb_gap - gap * (ncols - 1)) / ncols
    panels = []
    for r, v in enumerate(results):
        for c, gam in enumerate(gammas):
            g = next((g for g in v["groups"] if g["gamma"] == gam and g["field"] is not None), None)
            panels.append((r, c, v, g))
    speeds, prepared, top = [], {}, 0.0
    for r, c, v, g in panels:
        if g is None:
            continue
        f, d = g["field"], g["diameter"]
        unit = (g["period"] / d) if g["period"] else 1.0  # length/time -> d/cycle
        dx = float(f["x"][1] - f["x"][0]) if f["nx"] > 1 else 1.0
        dy = float(f["y"][1] - f["y"][0]) if f["ny"] > 1 else dx
        bin_mm = panel_w / f["nx"]
        bx = max(1, math.ceil(arrow_mm / bin_mm))
        by = max(1, math.ceil(arrow_mm / (bin_mm * dy / dx)))
        xc, yc, vx, vy, s = coarse(f, bx, by)
        ok = s >= max(min_fraction * s.max(), 1.0)
        vx, vy = vx * unit, vy * unit
        speed = np.hypot(vx, vy)
        speeds.extend(speed[ok].tolist())
        x_left = float(f["x"][0] - dx / 2)
        surf = g["final_surface_height"]["mean"]
        occupied = np.where(f["samples"].max(axis=1) > 0)[0]
        bed_top = (f["y"][occupied.max()] + dy / 2) / d if len(occupied) else f["y"][-1] / d
        top = max(top, (surf * 1.12 + 2) if surf is not None and np.isfinite(surf) else bed_top)
        prepared[(r, c)] = dict(xc=(xc - x_left) / d, yc=yc / d, vx=vx, vy=vy, ok=ok, speed=speed, d=d, dx=dx, dy=dy,
                                bx=bx, by=by, x_left=x_left, unit_known=bool(g["period"]))
    if not prepared:
        return False
    speeds = np.sort(np.asarray(speeds)) if speeds else np.array([1.0])
    vmax = float(np.quantile(speeds, 0.95)) if len(speeds) else 1.0
    vmax = vmax if vmax > 0 else (float(speeds.max()) or 1.0)
    norm = Normalize(0.0, vmax)
    cmap = plt.get_cmap("viridis")
    units_known = all(p["unit_known"] for p in prepared.values())
    unit_label = "d / cycle" if units_known else "length / time"
    any_p = next(iter(prepared.values()))
    width_d = (any_p["dx"] * len(any_p["xc"][0]) * any_p["bx"]) / any_p["d"]
    top = min(top, max(p["yc"].max() + p["dy"] * p["by"] / p["d"] for p in prepared.values()))
    panel_h = panel_w * top / max(width_d, 1e-9)
    fig_h = top_m + nrows * (title_h + panel_h) + (nrows - 1) * row_gap + xlab_h + key_h
    fig = plt.figure(figsize=(174 * MM, fig_h * MM))

    def box(x_mm, y_mm, w_mm, h_mm):  # y from the top of the figure
        return [x_mm / 174, 1 - (y_mm + h_mm) / fig_h, w_mm / 174, h_mm / fig_h]

    axes = [[fig.add_axes(box(left + c * (panel_w + gap), top_m + title_h + r * (title_h + panel_h + row_gap),
                                  panel_w, panel_h)) for c in range(ncols)] for r in range(nrows)]
    grid_h = nrows * (title_h + panel_h) + (nrows - 1) * row_gap - title_h
    key_room = 14.0 if grid_h > 40 else 0.0  # under the colour bar: the arrow key
    cax = fig.add_axes(box(174 - right - cb_w, top_m + title_h, cb_w, grid_h - key_room))
    q = None
    for r, c, v, g in panels:
        ax = axes[r][c]
        ax.set_title(f"Γ = {ens.fmt_gamma(gammas[c])}" + ("" if g is None else "\nwall layer " + (
            f"{g['wall_layer']['width_d']:.1f} ± {g['wall_layer']['sd_d']:.1f} d"
            if np.isfinite(g["wall_layer"]["width_d"]) and np.isfinite(g["wall_layer"]["sd_d"]) else "—")))
        if c == 0:
            ax.set_ylabel(f"{v['walls']} side walls\nheight above floor (d)")
        if r == nrows - 1:
            ax.set_xlabel("x from left wall (d)")
        if g is None:
            ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
            continue
        p, f = prepared[(r, c)], g["field"]
        d = p["d"]
        cnt = f["samples"] / max(f["samples"].max(), 1.0)
        cnt = np.ma.masked_where(f["samples"] <= 0, cnt)
        ext = (0, f["nx"] * p["dx"] / d, (f["y"][0] - p["dy"] / 2) / d, (f["y"][-1] + p["dy"] / 2) / d)
        ax.imshow(cnt, origin="lower", extent=ext, cmap="Greys", vmin=-0.15, vmax=3.2, aspect="auto",
                  interpolation="nearest")
        spacing = min(p["dx"] * p["bx"], p["dy"] * p["by"]) / d
        arrow = 0.85 * spacing  # an arrow of speed vmax spans 0.85 of the arrow spacing
        sp = np.where(p["ok"], p["speed"], np.nan)
        cap = np.where(sp > 1.3 * vmax, 1.3 * vmax / np.where(sp > 0, sp, 1.0), 1.0)
        m = p["ok"]
        q = ax.quiver(p["xc"][m], p["yc"][m], (p["vx"] * cap)[m], (p["vy"] * cap)[m], sp[m], cmap=cmap, norm=norm,
                      angles="xy", scale_units="xy", scale=vmax / arrow, width=0.012, headwidth=3.5,
                      headlength=4, headaxislength=3.5, pivot="middle")
        it = g["intruder_final"]
        if it["x"] is not None and it["height"] is not None:
            ax.add_patch(Circle(((it["x"] - p["x_left"]) / d, it["height"] / d), it["radius"] / d, fill=False,
                                lw=1.4, ls="-", ec="#D55E00"))
        ax.set_xlim(0, width_d)
        ax.set_ylim(0, top)
    for r in range(nrows):
        for c in range(ncols):
            if c > 0:
                axes[r][c].tick_params(labelleft=False)
            if r < nrows - 1:
                axes[r][c].tick_params(labelbottom=False)
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = fig.colorbar(sm, cax=cax, extend="max")
    cb.set_label(f"mean grain speed, box frame ({unit_label})")
    key = [Patch(facecolor="0.8", edgecolor="0.5", label="bed (grain samples; darker = more)"),
           Line2D([], [], marker="o", ls="", mfc="none", mec="#D55E00", mew=1.4, ms=9,
                  label="intruder, ensemble-mean final position")]
    fig.legend(handles=key, loc="lower left", ncol=2, frameon=False, bbox_to_anchor=(left / 174 - 0.01, 0.0),
               handletextpad=0.5, columnspacing=1.5, borderaxespad=0.2)
    if q is not None:
        # The arrow scale, under the colour bar (or beside the key when the panels are short).
        if key_room:
            kx, ky = 1 - (right + cb_w + 3) / 2 / 174, 1 - (top_m + title_h + grid_h - 0.6 * key_room) / fig_h
        else:
            kx, ky = 1 - (right + cb_w + 3) / 2 / 174, 0.5 * key_h / fig_h
        q.axes.quiverkey(q, kx, ky, vmax, f"{vmax:.2g} {unit_label}", labelpos="S", coordinates="figure",
                         fontproperties={"size": 9})
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study_dir", nargs="?", help="a study directory with study.json")
    ap.add_argument("--variant", action="append", default=[], metavar="DIR:LABEL:WALLS",
                    help="a sweep directory, its label and wall type (instead of STUDY_DIR)")
    ap.add_argument("--out", help="output directory (default STUDY_DIR/figures)")
    ap.add_argument("--title", help="a title over each figure (default none)")
    ap.add_argument("--gammas", default="1.0,1.2,1.5", help="Gammas of convection.png (default 1.0,1.2,1.5)")
    ap.add_argument("--dpi", type=int, default=300)
    ap.add_argument("--min-fraction", type=float, default=None,
                    help="no arrow where a block has fewer samples than this fraction of the panel's largest count "
                         "(default 0.5 for strobe_field, masking the bins visited only in flight; 0.1 for convection)")
    ap.add_argument("--arrow-mm", type=float, default=4.0, help="least spacing of the arrows at print size (mm)")
    ap.add_argument("--allow-partial", action="store_true", help="also use runs that are not ok but have a strobe.csv")
    ap.add_argument("--field", default="strobe_field", choices=ens.FIELDS,
                    help="the field of convection.png: strobe_field (strobe_field.csv, displacement from one strobe "
                         "to the next in the bed's centre-of-mass frame, default) or convection (convection.csv, "
                         "the runs' mean velocity over every sampled step, all phases)")
    args = ap.parse_args(argv)
    if args.min_fraction is None:
        args.min_fraction = 0.5 if args.field == "strobe_field" else 0.1
    if bool(args.study_dir) == bool(args.variant):
        ap.error("give either STUDY_DIR or --variant DIR:LABEL:WALLS ...")
    try:
        gammas = [float(x) for x in args.gammas.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--gammas {args.gammas}: expected comma-separated numbers")
    try:
        if args.study_dir:
            specs = study_specs(args.study_dir)
        else:
            specs = [ens.parse_spec(s) for s in args.variant]
            for spec, (d, label, walls) in zip(args.variant, specs):
                if walls is None:
                    raise ValueError(f"--variant {spec}: give the wall type: DIR:LABEL:frictional|frictionless")
        out = args.out or (os.path.join(args.study_dir, "figures") if args.study_dir else None)
        if not out:
            raise ValueError("--out is required with --variant")
        results = ordered(ens.aggregate(specs, args.allow_partial, args.field))
    except (ValueError, OSError) as e:
        print(f"plot_bne: {e}", file=sys.stderr)
        return 2
    for v in results:
        for e in v["excluded"]:
            print(f"plot_bne: {v['label']}: {e['name']} left out ({e['reason']})", file=sys.stderr)
    if not any(v["runs_used"] for v in results):
        print("plot_bne: no usable run (status ok with a strobe.csv)", file=sys.stderr)
        return 1
    os.makedirs(out, exist_ok=True)
    plt = setup_matplotlib()
    written = []
    p = os.path.join(out, "fig5.png")
    plot_series(plt, results, "intruder_height", "intruder height above floor (d)", p, args.title, args.dpi)
    written.append(p)
    p = os.path.join(out, "fig5_depth.png")
    plot_series(plt, results, "intruder_depth", "intruder depth below surface (d)", p, args.title, args.dpi)
    written.append(p)
    p = os.path.join(out, "rise.png")
    plot_rise(plt, results, p, args.title, args.dpi)
    written.append(p)
    p = os.path.join(out, "convection.png")
    chosen = pick_gammas(results, gammas)
    if chosen and plot_convection(plt, results, p, chosen, args.title, args.dpi, args.min_fraction, args.arrow_mm):
        written.append(p)
    else:
        print("plot_bne: no strobe_field.csv in any group: convection.png not written", file=sys.stderr)
    md = os.path.join(out, "ensemble.md")
    with open(md, "w", encoding="utf-8") as f:
        f.write(ens.to_markdown(results))
    js = os.path.join(out, "ensemble.json")
    with open(js, "w", encoding="utf-8") as f:
        json.dump(ens.jsonable(results), f, indent=1)
        f.write("\n")
    print(f"plot_bne: wrote {', '.join(written + [md, js])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
