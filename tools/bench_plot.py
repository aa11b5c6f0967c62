#!/usr/bin/python3
"""Plots of tools/bench.py's scaling.csv (the paper's Figures 3-4), with Debian's matplotlib.

  tools/bench_plot.py DIR     # reads DIR/scaling.csv, writes DIR/fig3_walltime.png,
                              # DIR/fig4_speedup_efficiency_<variant>.png, DIR/fig_variants.png

Every figure is drawn for print at one column, 85 mm wide, with all text at 9 pt or more
(at 300 dpi: 1004 px wide), in colour-blind-safe colours (Okabe-Ito) that also differ in
marker and line style. Figure 3 (performance): wall time per step vs grains, one panel per
backend variant, colour per detector (the paper's black/red/green), line style per thread
count. Figure 4: speedup and efficiency vs threads, one column per detector, one line per
grain count. fig_variants: speedup at the most threads of every variant, per detector and
grain count, as a table of coloured cells. The shaken Brazil-nut sample (the rows of workload
"shaken", issue 12) is its own series in each: stars at its N in Figure 3, its own curve in the
cells column of Figure 4, its own row in fig_variants.
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

WIDTH = 85 / 25.4  # inches: one print column
DPI = 300
FONT = 9           # pt, the least size of any text
plt.rcParams.update({
    "font.size": FONT, "axes.titlesize": FONT, "axes.labelsize": FONT, "xtick.labelsize": FONT,
    "ytick.labelsize": FONT, "legend.fontsize": FONT, "figure.titlesize": FONT + 1,
    "font.family": "DejaVu Sans", "axes.linewidth": 0.8, "lines.linewidth": 1.4,
    "lines.markersize": 4, "legend.frameon": False, "savefig.dpi": DPI,
})
# Okabe-Ito: black, vermillion and bluish green for the paper's black/red/green detectors.
COLOURS = {"all-pairs": "#000000", "verlet-list": "#D55E00", "cells": "#009E73"}
MARKERS = {"all-pairs": "o", "verlet-list": "s", "cells": "^"}
THREAD_STYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1))]
# Grain counts in Figure 4: blue, orange, reddish purple, sky blue, yellow (then repeat).
GRAIN_COLOURS = ["#0072B2", "#E69F00", "#CC79A7", "#56B4E9", "#F0E442"]
GRAIN_MARKERS = ["o", "s", "^", "D", "v"]
# The shaken sample: stars, blue in Figure 3 (not a detector's colour), vermillion dashed in
# Figure 4 (not a grain count's colour).
SHAKEN_MARKER = "*"
SHAKEN_SIZE = 7
SHAKEN_COLOUR3 = "#0072B2"
SHAKEN_COLOUR4 = "#D55E00"


def shaken_label(rows, sep=" "):
    r = rows[0]
    return "shaken sample%s(%d, %s)" % (sep, r["grains"], r["detector"])


def read(path):
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def save(fig, path):
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    print("bench_plot: %s (%d KB)" % (path, os.path.getsize(path) // 1024))


def count(n):
    """A grain count in plain full-size digits: 100, 1k, 10k, 100k, 1M (no superscripts)."""
    for div, unit in ((10 ** 6, "M"), (10 ** 3, "k")):
        if n >= div and n % div == 0:
            return "%d%s" % (n // div, unit)
    return "%d" % n


def seconds(t):
    """A duration with its unit: 10 us, 100 us, 1 ms, 10 ms, 1 s."""
    for div, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "\u00b5s"), (1e-9, "ns")):
        if t >= div * 0.999:
            return "%g %s" % (round(t / div, 3), unit)
    return "%g s" % t


def figure3(rows, variants, detectors, threads, grains, out, shaken=()):
    """Wall time per step vs grains, one panel per variant; the shaken sample's stars at its N."""
    ncol = 2 if len(variants) > 1 else 1
    cells = len(variants) + 1  # one more for the legend
    nrow = (cells + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(WIDTH, 0.5 + 1.45 * nrow), squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    per_step = [r["wall_s"] / float(r["steps"]) for r in list(rows) + list(shaken) if r["wall_s"] > 0]
    ydecades = range(int(math.floor(math.log10(min(per_step)))),
                     int(math.ceil(math.log10(max(per_step)))) + 1)
    for k, v in enumerate(variants):
        ax = axes[k // ncol][k % ncol]
        for d in detectors:
            for ti, t in enumerate(threads):
                pts = sorted((r["grains"], r["wall_s"] / float(r["steps"])) for r in rows
                             if r["variant"] == v and r["detector"] == d and r["threads"] == t)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], color=COLOURS[d],
                            linestyle=THREAD_STYLES[ti % len(THREAD_STYLES)], marker=MARKERS[d],
                            markerfacecolor="white" if ti else COLOURS[d])
        for ti, t in enumerate(threads):
            pts = [(r["grains"], r["wall_s"] / float(r["steps"])) for r in shaken
                   if r["variant"] == v and r["threads"] == t]
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], linestyle="none", marker=SHAKEN_MARKER,
                        markersize=SHAKEN_SIZE, color=SHAKEN_COLOUR3,
                        markerfacecolor="white" if ti else SHAKEN_COLOUR3, zorder=3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        decades = range(int(math.floor(math.log10(min(grains)))),
                        int(math.ceil(math.log10(max(grains)))) + 1)
        ax.set_xticks([10.0 ** e for e in decades])
        ax.set_xticklabels([count(10 ** e) for e in decades])
        ax.set_title(v, pad=2)
        ax.grid(True, which="major", alpha=0.3)
        ax.tick_params(which="minor", length=0)
        ax.set_yticks([10.0 ** e for e in ydecades])
        ax.set_yticklabels([seconds(10.0 ** e) for e in ydecades])
        if k + ncol >= len(variants):  # no panel below: label the grain axis here
            ax.xaxis.set_tick_params(labelbottom=True)
    # Legend in the first free cell; the other free cells are blank.
    free = [axes[k // ncol][k % ncol] for k in range(len(variants), nrow * ncol)]
    for ax in free:
        ax.axis("off")
    handles = [Line2D([], [], color=COLOURS[d], marker=MARKERS[d], label=d) for d in detectors]
    handles += [Line2D([], [], color="0.3", linestyle=THREAD_STYLES[ti % len(THREAD_STYLES)],
                       marker="o", markerfacecolor="white" if ti else "0.3",
                       label="%d thread%s" % (t, "" if t == 1 else "s"))
                for ti, t in enumerate(threads)]
    if shaken:
        handles.append(Line2D([], [], color=SHAKEN_COLOUR3, linestyle="none", marker=SHAKEN_MARKER,
                              markersize=SHAKEN_SIZE, label=shaken_label(shaken, "\n")))
    free[0].legend(handles=handles, loc="center", handlelength=2.2, borderaxespad=0)
    fig.supxlabel("grains N", fontsize=FONT)
    fig.supylabel("wall time per step", fontsize=FONT)
    fig.suptitle("Figure 3: wall time of the step loop vs grains")
    save(fig, os.path.join(out, "fig3_walltime.png"))


def figure4(rows, v, detectors, threads, grains, out, shaken=()):
    """Speedup and efficiency vs threads for variant v, one column per detector; the shaken
    sample's curve in its detector's column."""
    with_shaken = any(r["variant"] == v and r["speedup"] for r in shaken)
    fig = plt.figure(figsize=(WIDTH, 4.3 if with_shaken else 3.9), layout="constrained")
    gs = fig.add_gridspec(3, len(detectors), height_ratios=[1, 1, 0.56 if with_shaken else 0.3])
    axes = [[], []]
    for c in range(len(detectors)):
        for row in (0, 1):
            share = dict(sharey=axes[row][0]) if c else {}
            if row:
                share["sharex"] = axes[0][c]
            axes[row].append(fig.add_subplot(gs[row, c], **share))
            if c:
                axes[row][c].tick_params(labelleft=False)
        axes[0][c].tick_params(labelbottom=False)
    legend_ax = fig.add_subplot(gs[2, :])
    legend_ax.axis("off")
    for c, d in enumerate(detectors):
        for gi, n in enumerate(grains):
            pts = sorted((r["threads"], r["speedup"], r["efficiency"]) for r in rows
                         if r["variant"] == v and r["detector"] == d and r["grains"] == n
                         and r["speedup"])
            if not pts:
                continue
            style = dict(color=GRAIN_COLOURS[gi % len(GRAIN_COLOURS)],
                         marker=GRAIN_MARKERS[gi % len(GRAIN_MARKERS)])
            axes[0][c].plot([p[0] for p in pts], [p[1] for p in pts], **style)
            axes[1][c].plot([p[0] for p in pts], [p[2] for p in pts], **style)
        pts = sorted((r["threads"], r["speedup"], r["efficiency"]) for r in shaken
                     if r["variant"] == v and r["detector"] == d and r["speedup"])
        if pts:
            style = dict(color=SHAKEN_COLOUR4, marker=SHAKEN_MARKER, markersize=SHAKEN_SIZE, linestyle="--", zorder=3)
            axes[0][c].plot([p[0] for p in pts], [p[1] for p in pts], **style)
            axes[1][c].plot([p[0] for p in pts], [p[2] for p in pts], **style)
        axes[0][c].plot(threads, threads, color="0.45", linewidth=1.0, linestyle=":")
        axes[1][c].axhline(1.0, color="0.45", linewidth=1.0, linestyle=":")
        axes[0][c].set_title(d, pad=2)
        axes[1][c].set_xticks(threads)
        axes[1][c].set_xlim(min(threads) - 0.25, max(threads) + 0.25)
        for ax in (axes[0][c], axes[1][c]):
            ax.grid(True, alpha=0.3)
        axes[1][c].set_ylim(0, 1.25)
    axes[0][0].set_ylabel("speedup T1/Tp")
    axes[1][0].set_ylabel("efficiency")
    handles = [Line2D([], [], color=GRAIN_COLOURS[gi % len(GRAIN_COLOURS)],
                      marker=GRAIN_MARKERS[gi % len(GRAIN_MARKERS)], label="N = " + count(n))
               for gi, n in enumerate(grains)
               if any(r["variant"] == v and r["grains"] == n and r["speedup"] for r in rows)]
    handles.append(Line2D([], [], color="0.45", linewidth=1.0, linestyle=":", label="ideal"))
    for c in range(len(detectors)):
        axes[1][c].set_xlabel("threads p")
    fig.suptitle("Figure 4: speedup and efficiency\nof %s" % v)
    first = legend_ax.legend(handles=handles, loc="upper center" if with_shaken else "center", ncol=3,
                             handlelength=1.8, columnspacing=1.0, borderaxespad=0)
    if with_shaken:  # the shaken sample's entry on a line of its own, below the grain counts
        legend_ax.add_artist(first)
        legend_ax.legend(handles=[Line2D([], [], color=SHAKEN_COLOUR4, marker=SHAKEN_MARKER, markersize=SHAKEN_SIZE,
                                         linestyle="--", label=shaken_label(shaken))],
                         loc="lower center", handlelength=1.8, borderaxespad=0)
    save(fig, os.path.join(out, "fig4_speedup_efficiency_%s.png" % v.replace(":", "_")))


def figure_variants(rows, variants, detectors, threads, grains, out, shaken=()):
    """Speedup at the most threads, rows (detector, N) x columns variant, printed in the cells;
    the shaken sample's row last, in a group of its own."""
    tmax = max(threads)
    groups = [(d, n) for d in detectors for n in grains
              if any(r["detector"] == d and r["grains"] == n and r["threads"] == tmax
                     and r["speedup"] for r in rows)]
    if any(r["threads"] == tmax and r["speedup"] for r in shaken):
        groups.append(("shaken", shaken[0]["grains"]))
    if not groups or tmax <= 1:
        return
    table = []
    for d, n in groups:
        line = []
        for v in variants:
            src = shaken if d == "shaken" else rows
            m = [r["speedup"] for r in src if r["variant"] == v and (d == "shaken" or r["detector"] == d)
                 and r["grains"] == n and r["threads"] == tmax]
            line.append(m[0] if m and m[0] else float("nan"))
        table.append(line)
    fig, ax = plt.subplots(figsize=(WIDTH, 2.2 + 0.24 * len(groups)), layout="constrained")
    # Blue: faster on tmax threads than on one; red: slower; white: the same.
    norm = TwoSlopeNorm(vmin=0.5, vcenter=1.0, vmax=max(2.0, float(tmax)))
    ax.imshow(table, cmap="RdBu", norm=norm, aspect="auto")
    for i, line in enumerate(table):
        for j, s in enumerate(line):
            if s == s:
                shade = abs(norm(s) - 0.5) > 0.33
                ax.text(j, i, "%.2f" % s if s >= 0.095 else "%.1g" % s, ha="center", va="center",
                        color="white" if shade else "black")
    ax.set_xticks(range(len(variants)))
    ax.set_xticklabels(variants, rotation=90)
    ax.set_yticks(range(len(groups)))
    ax.set_yticklabels([count(n) for d, n in groups])
    ax.tick_params(length=0)
    # The detectors label their rows' group, written along the left side.
    starts = [i for i in range(len(groups)) if i == 0 or groups[i][0] != groups[i - 1][0]]
    for k, i in enumerate(starts):
        j = starts[k + 1] if k + 1 < len(starts) else len(groups)
        if i:
            ax.axhline(i - 0.5, color="black", linewidth=1.2)
        ax.annotate(groups[i][0], xy=(-0.17, 0.5 * (i + j - 1)), xycoords=("axes fraction", "data"),
                    rotation=90, ha="center", va="center", annotation_clip=False)
    ax.annotate("grains N", xy=(-0.02, -0.55), xycoords=("axes fraction", "data"), ha="right",
                va="bottom", annotation_clip=False)
    ax.set_xlabel("backend:partitioner or schedule")
    ax.set_title("Speedup T1/T%d on %d threads\n(blue: faster than 1 thread, red: slower)"
                 % (tmax, tmax))
    save(fig, os.path.join(out, "fig_variants.png"))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    rows = read(os.path.join(out, "scaling.csv"))
    for r in rows:
        r["workload"] = r.get("workload") or "bed"  # (a scaling.csv from before issue 12 has no workload)
        r["grains"], r["threads"] = int(r["grains"]), int(r["threads"])
        r["wall_s"] = float(r["wall_s"])
        r["speedup"] = float(r["speedup"]) if r["speedup"] else None
        r["efficiency"] = float(r["efficiency"]) if r["efficiency"] else None
    detectors = [d for d in COLOURS if any(r["detector"] == d for r in rows)]
    variants = []
    for r in rows:
        if r["variant"] != "serial" and r["variant"] not in variants:
            variants.append(r["variant"])
    threads = sorted({r["threads"] for r in rows})
    shaken = [r for r in rows if r["workload"] == "shaken"]
    rows = [r for r in rows if r["workload"] != "shaken"]
    grains = sorted({r["grains"] for r in rows})

    figure3(rows, variants, detectors, threads, grains, out, shaken)
    for v in variants:
        figure4(rows, v, detectors, threads, grains, out, shaken)
    figure_variants(rows, variants, detectors, threads, grains, out, shaken)


if __name__ == "__main__":
    main()
