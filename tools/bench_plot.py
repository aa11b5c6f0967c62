#!/usr/bin/python3
"""Plots of tools/bench.py's scaling.csv (the paper's Figures 3-4), with Debian's matplotlib.

  tools/bench_plot.py DIR     # reads DIR/scaling.csv, writes DIR/fig3_walltime.png,
                              # DIR/fig4_speedup_efficiency_<variant>.png, DIR/fig_variants.png

Figure 3 (performance): wall time vs number of grains, one panel per backend variant, colour per
detector (the paper's black/red/green), line style per thread count. Figure 4: speedup and
efficiency vs threads, one column per detector, one line per grain count. fig_variants: speedup
at the most threads of every variant, per detector and grain count.
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = {"all-pairs": "black", "verlet-list": "tab:red", "cells": "tab:green"}
STYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1))]
DPI = 80


def read(path):
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def save(fig, path):
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    print("bench_plot: %s (%d KB)" % (path, os.path.getsize(path) // 1024))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    rows = read(os.path.join(out, "scaling.csv"))
    for r in rows:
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
    grains = sorted({r["grains"] for r in rows})

    # Figure 3: wall time vs N.
    ncol = min(4, max(1, len(variants)))
    nrow = (len(variants) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.8 * nrow), squeeze=False, sharex=True, sharey=True)
    for k, v in enumerate(variants):
        ax = axes[k // ncol][k % ncol]
        for d in detectors:
            for ti, t in enumerate(threads):
                pts = sorted((r["grains"], r["wall_s"] / float(r["steps"])) for r in rows
                             if r["variant"] == v and r["detector"] == d and r["threads"] == t)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], color=COLOURS[d], linestyle=STYLES[ti % len(STYLES)],
                            marker="o", markersize=3, label="%s, %d thr" % (d, t))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(v, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        if k % ncol == 0:
            ax.set_ylabel("wall time per step [s]", fontsize=8)
        if k // ncol == nrow - 1:
            ax.set_xlabel("grains", fontsize=8)
        ax.tick_params(labelsize=7)
    for k in range(len(variants), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=7, ncol=1 if len(variants) % ncol else len(detectors))
    fig.suptitle("Figure 3: performance (wall time of the step loop vs grains)", fontsize=10)
    fig.tight_layout()
    save(fig, os.path.join(out, "fig3_walltime.png"))

    # Figure 4: speedup and efficiency vs threads, per variant.
    cmap = plt.get_cmap("viridis")
    for v in variants:
        fig, axes = plt.subplots(2, len(detectors), figsize=(3.2 * len(detectors), 5.2), squeeze=False, sharex=True)
        for c, d in enumerate(detectors):
            for gi, n in enumerate(grains):
                pts = sorted((r["threads"], r["speedup"], r["efficiency"]) for r in rows
                             if r["variant"] == v and r["detector"] == d and r["grains"] == n and r["speedup"])
                if not pts:
                    continue
                col = cmap(gi / max(1, len(grains) - 1))
                axes[0][c].plot([p[0] for p in pts], [p[1] for p in pts], marker="o", markersize=3, color=col, label="N=%d" % n)
                axes[1][c].plot([p[0] for p in pts], [p[2] for p in pts], marker="o", markersize=3, color=col, label="N=%d" % n)
            axes[0][c].plot(threads, threads, color="grey", linewidth=0.8, linestyle=":", label="ideal")
            axes[1][c].axhline(1.0, color="grey", linewidth=0.8, linestyle=":")
            axes[0][c].set_title(d, fontsize=9, color=COLOURS[d])
            axes[1][c].set_xlabel("threads", fontsize=8)
            axes[1][c].set_xticks(threads)
            for ax in (axes[0][c], axes[1][c]):
                ax.grid(True, alpha=0.3)
                ax.tick_params(labelsize=7)
            axes[1][c].set_ylim(0, 1.2)
        axes[0][0].set_ylabel("speedup T1/Tp", fontsize=8)
        axes[1][0].set_ylabel("efficiency", fontsize=8)
        axes[0][-1].legend(fontsize=7)
        fig.suptitle("Figure 4: speedup and efficiency, %s" % v, fontsize=10)
        fig.tight_layout()
        save(fig, os.path.join(out, "fig4_speedup_efficiency_%s.png" % v.replace(":", "_")))

    # Variants side by side: speedup at the most threads.
    tmax = max(threads)
    groups = [(d, n) for d in detectors for n in grains
              if any(r["detector"] == d and r["grains"] == n and r["threads"] == tmax and r["speedup"] for r in rows)]
    if groups and tmax > 1:
        fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(groups)), 3.4))
        width = 0.8 / max(1, len(variants))
        for vi, v in enumerate(variants):
            ys = []
            for d, n in groups:
                m = [r["speedup"] for r in rows if r["variant"] == v and r["detector"] == d and r["grains"] == n and r["threads"] == tmax]
                ys.append(m[0] if m and m[0] else 0.0)
            ax.bar([i + vi * width for i in range(len(groups))], ys, width, label=v)
        ax.axhline(tmax, color="grey", linestyle=":", linewidth=0.8)
        ax.set_xticks([i + 0.4 - width / 2 for i in range(len(groups))])
        ax.set_xticklabels(["%s\nN=%d" % (d, n) for d, n in groups], fontsize=7)
        ax.set_ylabel("speedup at %d threads" % tmax, fontsize=8)
        ax.legend(fontsize=6, ncol=4)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_title("Speedup T1/T%d per backend and partitioner/schedule" % tmax, fontsize=10)
        fig.tight_layout()
        save(fig, os.path.join(out, "fig_variants.png"))


if __name__ == "__main__":
    main()
