#!/usr/bin/python3
"""The paper's Figure 5 from a sweep directory written by tools/sweep.py.

    tools/plot_fig5.py SWEEP_DIR [--png SWEEP_DIR/fig5.png] [--table SWEEP_DIR/fig5_table.md]

Reads SWEEP_DIR/manifest.json and every run's trace.csv and summary.json, and draws the
intruder height (mean grain diameters above the floor) against the number of shaking cycles
(counted from the start of the shaking: (time - t_start) / period), one curve per Gamma, one
panel per wall friction: frictional walls left, frictionless walls right.

The height above the floor jumps within a cycle: the bed takes off when the box decelerates
faster than g, and at large Gamma it flies as a dilute gas (a few percent of its contacts
left) and needs a cycle or more to compact again, so a fixed phase catches it landed in one
cycle and in the air in the next. By default the curves therefore have one point per cycle,
at the traced row of that cycle with the most grain-grain contacts: the most compact bed of
the cycle (--sample compact). --sample min takes the lowest height of each cycle, --sample
phase the row closest to the phase the shaking started at (--phase to choose another), and
--sample raw draws every traced row.

The Markdown table has, per run: Gamma, wall friction, cycles, initial height, final height
(both sampled as the curves are), rise, the cycles it took to rise half-way from the initial
to the final height ("—" when it rose less than one diameter), linearly interpolated between
the points, the highest point of the curve, and the run's status.

Needs matplotlib (Debian: python3-matplotlib, hence /usr/bin/python3).
"""

import argparse
import csv
import json
import math
import os
import sys

from run_files import load_config, overrides_dict, read_json


def run_settings(run, sweep_dir, manifest):
    """Effective gamma, wall friction, shaking start (steps, time, phase) of a run."""
    over = overrides_dict(run.get("overrides", []))
    cfg = load_config((manifest.get("sweep") or {}).get("config"))

    def get(key, default=None):
        if key in over:
            return over[key]
        sec, _, name = key.partition(".")
        return (cfg.get(sec) or {}).get(name, default)

    summary = read_json(os.path.join(sweep_dir, run["dir"], "summary.json")) or {}
    shaking = summary.get("shaking") or {}
    gamma = shaking.get("gamma", get("shaking.gamma"))
    friction = get("walls.friction", get("material.friction", 0.5))
    return {
        "gamma": float(gamma) if gamma is not None else float("nan"),
        "friction": float(friction),
        "start_steps": float(get("shaking.start_steps", 0) or 0),
        "start_time": float(get("shaking.start_time", 0.0) or 0.0),
        "start_phase": float(get("shaking.start_phase", 0.0) or 0.0),
        "dt": summary.get("dt"),
        "period": shaking.get("period"),
        "summary": summary,
    }


def read_trace(path):
    t, h, ph, nc = [], [], [], []
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            try:
                vals = float(row["time"]), float(row["intruder_height"]), float(row["phase"]), float(row["contacts"])
            except (KeyError, TypeError, ValueError):
                continue  # a torn last row
            for lst, v in zip((t, h, ph, nc), vals):
                lst.append(v)
    return t, h, ph, nc


def shaking_series(t, h, ph, nc, s, mode, phase):
    """(raw cycles, raw heights, cycles, heights) from the shaking start on, one point per cycle
    chosen by mode (compact | min | phase | raw); the first point is the shaking start."""
    period = s["period"]
    if not period or not s["dt"]:
        return [], [], [], []
    t0 = s["start_time"] + s["start_steps"] * s["dt"]
    rows = [((ti - t0) / period, hi, pi, ni) for ti, hi, pi, ni in zip(t, h, ph, nc) if ti - t0 >= -1e-9 * period]
    if not rows:
        return [], [], [], []
    raw_c = [r[0] for r in rows]
    raw_h = [r[1] for r in rows]
    if mode == "raw":
        return raw_c, raw_h, raw_c, raw_h
    cs, hs = [rows[0][0]], [rows[0][1]]  # the settled bed at the shaking start
    if mode == "phase":
        # For each whole number of cycles since the phase, the row closest to it (within 0.1).
        shift = (phase - s["start_phase"]) % 1.0
        best = {}
        for c, hi, _, _ in rows:
            k = round(c - shift)
            if k >= 1 and abs(c - shift - k) <= 0.1 and (k not in best or abs(c - shift - k) < abs(best[k][0] - shift - k)):
                best[k] = (c, hi)
        for k in sorted(best):
            cs.append(best[k][0])
            hs.append(best[k][1])
        return raw_c, raw_h, cs, hs
    groups = {}
    for r in rows[1:]:
        k = math.ceil(r[0] - 1e-6) - 1  # cycle k is (k, k + 1]
        groups.setdefault(k, []).append(r)
    last = max(groups) if groups else -1
    typical = sorted(len(g) for g in groups.values())[len(groups) // 2] if groups else 0
    for k in sorted(groups):
        g = groups[k]
        if k == last and len(g) < typical / 2:
            continue  # a barely started last cycle
        pick = min(g, key=lambda r: r[1]) if mode == "min" else max(g, key=lambda r: (r[3], -r[1]))
        cs.append(pick[0])
        hs.append(pick[1])
    return raw_c, raw_h, cs, hs


def half_rise(cs, hs, h0, h1):
    """Cycles until the height first reaches h0 + (h1 - h0) / 2, interpolated; None if no rise."""
    if h1 - h0 < 1.0:
        return None
    target = h0 + 0.5 * (h1 - h0)
    for i in range(1, len(cs)):
        if hs[i] >= target:
            a, b = hs[i - 1], hs[i]
            f = (target - a) / (b - a) if b != a else 1.0
            return cs[i - 1] + f * (cs[i] - cs[i - 1])
    return None


def fmt_friction(mu):
    return f"{mu:g}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--png", help="output PNG (default SWEEP_DIR/fig5.png)")
    ap.add_argument("--table", help="output Markdown table (default SWEEP_DIR/fig5_table.md)")
    ap.add_argument("--sample", choices=["compact", "min", "phase", "raw"], default="compact",
                    help="which height of each cycle to plot (default compact: the row with the most contacts)")
    ap.add_argument("--phase", type=float, help="with --sample phase: the phase in [0,1) (default: the start phase)")
    ap.add_argument("--dpi", type=int, default=100)
    ap.add_argument("--title", default="Brazil nut effect: intruder height vs shaking cycles")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = args.sweep_dir
    manifest = read_json(os.path.join(d, "manifest.json"))
    if not manifest:
        print(f"plot_fig5: {d}/manifest.json: missing or not JSON", file=sys.stderr)
        return 2
    png = args.png or os.path.join(d, "fig5.png")
    table = args.table or os.path.join(d, "fig5_table.md")

    rows = []
    for run in manifest.get("runs", []):
        trace = os.path.join(d, run["dir"], "trace.csv")
        if not os.path.isfile(trace):
            print(f"plot_fig5: {run['name']}: no trace.csv (status {run.get('status')}), left out", file=sys.stderr)
            continue
        s = run_settings(run, d, manifest)
        t, h, ph, nc = read_trace(trace)
        phase = s["start_phase"] if args.phase is None else args.phase
        raw_c, raw_h, cs, hs = shaking_series(t, h, ph, nc, s, args.sample, phase)
        if not cs:
            print(f"plot_fig5: {run['name']}: no rows after the shaking start, left out", file=sys.stderr)
            continue
        rows.append({"run": run, "s": s, "raw_c": raw_c, "raw_h": raw_h, "cs": cs, "hs": hs})
    if not rows:
        print("plot_fig5: no run with a trace", file=sys.stderr)
        return 1

    frictions = sorted({r["s"]["friction"] for r in rows}, reverse=True)  # frictional first
    gammas = sorted({r["s"]["gamma"] for r in rows})
    cmap = plt.get_cmap("viridis")
    colour = {g: cmap(0.92 * i / max(1, len(gammas) - 1)) for i, g in enumerate(gammas)}

    fig, axes = plt.subplots(1, len(frictions), figsize=(5.6 * len(frictions), 4.6), sharey=True, squeeze=False)
    for ax, mu in zip(axes[0], frictions):
        for r in sorted((r for r in rows if r["s"]["friction"] == mu), key=lambda r: r["s"]["gamma"]):
            g = r["s"]["gamma"]
            ok = r["run"].get("status") == "ok"
            label = f"Γ = {g:g}" + ("" if ok else f" ({r['run'].get('status')})")
            ax.plot(r["cs"], r["hs"], color=colour[g], lw=1.4 if args.sample != "raw" else 0.8,
                    ls="-" if ok else "--", label=label)
        ax.set_title(f"frictional walls (μ_wall = {mu:g})" if mu > 0 else "frictionless walls (μ_wall = 0)")
        ax.set_xlabel("shaking cycles")
        ax.grid(alpha=0.3)
        ax.set_xlim(left=0)
    ylabel = {"compact": "intruder height (d), most compact bed of each cycle",
              "min": "intruder height (d), lowest of each cycle",
              "phase": "intruder height (d), once per cycle at a fixed phase",
              "raw": "intruder height above the floor (grain diameters)"}[args.sample]
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(loc="upper left", fontsize=8, frameon=False)
    first = rows[0]["s"]["summary"]
    fig.suptitle(f"{args.title} ({first.get('particles', '?')} particles)", fontsize=11)
    fig.tight_layout()
    fig.savefig(png, dpi=args.dpi)
    plt.close(fig)

    lines = [
        "| Γ | wall friction | cycles | initial height (d) | final height (d) | rise (d) | cycles to half rise "
        "| highest (d) | status |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|:---|",
    ]
    for r in sorted(rows, key=lambda r: (-r["s"]["friction"], r["s"]["gamma"])):
        h0, h1 = r["hs"][0], r["hs"][-1]
        hr = half_rise(r["cs"], r["hs"], h0, h1)
        lines.append(
            f"| {r['s']['gamma']:g} | {fmt_friction(r['s']['friction'])} | {math.floor(r['raw_c'][-1] + 1e-6):d} | {h0:.2f} | {h1:.2f} | "
            f"{h1 - h0:+.2f} | {'—' if hr is None else f'{hr:.1f}'} | {max(r['hs']):.2f} | {r['run'].get('status')} |")
    lines.append("")
    how = {"compact": "once per cycle, at the traced row with the most grain contacts (the most compact bed)",
           "min": "once per cycle, the lowest height of the cycle",
           "phase": "once per cycle, at a fixed phase",
           "raw": "at every traced row"}[args.sample]
    lines.append(f"Heights in mean grain diameters above the floor, {how}; initial = at the shaking start, final = "
                 "in the last whole cycle. Half rise: cycles until the height first reached (initial + final) / 2, "
                 "interpolated between the points; — when the rise is below one diameter. Highest: the largest of "
                 "these heights.")
    with open(table, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    print(f"plot_fig5: wrote {png} and {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
