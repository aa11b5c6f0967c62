#!/usr/bin/env python3
"""Unit check of tools/bne_ensemble.py and tools/plot_bne.py on synthetic sweeps (ctest label `unit`):

    test_ensemble.py WORK_DIR

Builds fake tools/sweep.py output directories in WORK_DIR (manifest.json as sweep.py writes it,
run directories with summary.json, strobe.csv and strobe_field.csv; no grainflow needed) whose
means and spreads are known exactly, and checks:

1. grouping by Gamma across seeds; a run with status "failed" (and, without --allow-partial, an
   "interrupted" one) is left out; with allow_partial the interrupted run counts and the
   cycles are truncated to the ones every run has;
2. per-cycle mean and standard error (sd ddof 1 / sqrt n) of heights h(c) = 2 + ramp(c) + o_s with
   offsets o_s = -0.2 .. 0.2 (SE = sqrt(0.005)) to 1e-12; a torn last strobe row is skipped;
3. the rise time of a linear ramp that plateaus (12.5 cycles), the stationary height, the
   stopped rule on a still-rising run (not stopped), on a run at the surface (stopped), and a
   rise below 1 d (no rise time);
4. the sample-weighted combination of the seeds' fields, the wall-layer width of a field with a
   known downward layer of 2 bins along each wall (2.5 bins = 5 d to the first upward bin centre,
   4.33 d to the interpolated crossing), the small-grain diameter and intruder from final_state.csv;
5. the CLI: JSON and Markdown written, one-line error and exit 2 for a missing directory;
6. tools/plot_bne.py writes fig5.png, fig5_depth.png, rise.png and convection.png from a
   synthetic two-wall-type study (study.json), and from --variant (skipped, exit 77, without
   matplotlib);
7. tools/bne_study.py drives tools/sweep.py with a fake grainflow (a script writing the run
   files): both wall types, the frictionless overrides, the step count, study.json, the figures,
   and a second invocation skips the finished runs.

Exit 0 on success, 1 on a failure, 77 (skip) when /usr/bin/python3 has no numpy.
"""

import json
import math
import os
import random
import shutil
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.dirname(os.path.dirname(HERE))
TOOLS = os.path.join(SRC, "tools")
sys.path.insert(0, HERE)
from bne_common import SKIP, check, fail, has_matplotlib  # noqa: E402

try:
    import numpy as np  # noqa: E402
except ImportError:
    np = None

OFFSETS = [-0.2, -0.1, 0.0, 0.1, 0.2]  # mean 0, sample sd sqrt(0.025), SE sqrt(0.005)
SE = math.sqrt(0.005)
NX, NY, WIDTH, HEIGHT = 20, 30, 80.0, 150.0  # bins of 4 x 5 length units (2 x 2.5 d)
PERIOD = 16.684174136625568


# -- synthetic sweep directories ------------------------------------------------------------------
def write_strobe(path, heights, surfaces, torn=False):
    lines = ["# grainflow run_id 0123abcd", ",".join(
        ["cycle", "step", "time", "phase", "floor_y", "intruder_height", "surface_height", "intruder_depth",
         "contacts", "kinetic_energy"])]
    for c, (h, s) in enumerate(zip(heights, surfaces)):
        lines.append(f"{c},{8000 + 2500 * c},{PERIOD * (c + 0.48):.9g},0.25,0.1,{h!r},{s!r},{s - h!r},4800,0.5")
    text = "\n".join(lines) + "\n"
    if torn:
        text += f"{len(heights)},{8000 + 2500 * len(heights)},1.5,0.25,0.1,99.0,"  # cut off mid-row
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def write_field(path, vx_fn, vy_fn, samples_fn):
    rows = ["ix,iy,x,y,vx,vy,samples"]
    for iy in range(NY):
        for ix in range(NX):
            n = samples_fn(ix, iy)
            vx, vy = (vx_fn(ix, iy), vy_fn(ix, iy)) if n > 0 else (0.0, 0.0)
            rows.append(f"{ix},{iy},{(ix + 0.5) * WIDTH / NX:.6g},{(iy + 0.5) * HEIGHT / NY:.6g},{vx!r},{vy!r},{n}")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(rows) + "\n")


def write_sweep(out, runs, fixed=None):
    """runs: [{gamma, seed, status, heights, surfaces, field: (vx_fn, vy_fn, samples_fn) | None,
    bed: (phi, z) | None, final_state: [(x, y, r)] | None, torn}] -> a sweep directory."""
    os.makedirs(out, exist_ok=True)
    fixed = dict(fixed or {})
    entries = []
    for r in runs:
        name = f"gamma-{r['gamma']:g}_seed-{r['seed']}"
        d = os.path.join(out, name)
        os.makedirs(d, exist_ok=True)
        params = {"shaking.gamma": r["gamma"], "particles.seed": r["seed"]}
        overrides = [f"{k}={v}" for k, v in params.items()] + [f"{k}={v}" for k, v in fixed.items()]
        summary = {"status": "ok" if r.get("status", "ok") == "ok" else "interrupted", "dt": PERIOD / 2500,
                   "shaking": {"gamma": r["gamma"], "period": PERIOD}, "state_hash": "0" * 16,
                   "intruder_height": r["heights"][-1]}
        if r.get("bed"):
            summary["settled_bed"] = {"step": 8000, "time": 53.4, "packing_fraction": r["bed"][0],
                                      "coordination": r["bed"][1], "surface_height": r["surfaces"][0],
                                      "kinetic_energy": 1e-6}
        with open(os.path.join(d, "summary.json"), "w") as f:
            json.dump(summary, f)
        with open(os.path.join(d, "sweep_params.json"), "w") as f:
            json.dump({"config": "/nonexistent/brazil_nut.toml", "config_sha256": "0" * 64, "overrides": overrides}, f)
        write_strobe(os.path.join(d, "strobe.csv"), r["heights"], r["surfaces"], r.get("torn", False))
        if r.get("field"):  # the same grid and columns in both fields of a run
            write_field(os.path.join(d, "strobe_field.csv"), *r["field"])
            write_field(os.path.join(d, "convection.csv"), *r["field"])
        if r.get("final_state"):
            with open(os.path.join(d, "final_state.csv"), "w") as f:
                f.write("id,x,y,vx,vy,radius\n")
                for i, (x, y, rad) in enumerate(r["final_state"]):
                    f.write(f"{i},{x!r},{y!r},0,0,{rad!r}\n")
        status = r.get("status", "ok")
        entries.append({
            "name": name, "dir": name, "parameters": params, "fixed": fixed, "overrides": overrides,
            "seed": r["seed"], "grainflow_version": "0.0.0-test", "status": status,
            "exit_code": 0 if status == "ok" else (6 if status == "interrupted" else 1), "wall_seconds": 1.0,
            "started": "2024-01-01T00:00:00+00:00", "finished": "2024-01-01T00:00:01+00:00",
            "results": {"intruder_height": r["heights"][-1], "state_hash": "0" * 16, "gamma": r["gamma"],
                        "period": PERIOD, "summary_status": summary["status"]}})
    gammas = sorted({r["gamma"] for r in runs})
    seeds = sorted({r["seed"] for r in runs})
    manifest = {"manifest_version": 1,
                "sweep": {"command": "tools/sweep.py (synthetic)", "grainflow": "/nonexistent/grainflow",
                          "grainflow_version": "0.0.0-test", "config": "/nonexistent/brazil_nut.toml",
                          "config_sha256": "0" * 64,
                          "axes": {"shaking.gamma": gammas, "particles.seed": seeds}, "fixed": fixed, "jobs": 1,
                          "first_started": "2024-01-01T00:00:00+00:00", "started": "2024-01-01T00:00:00+00:00",
                          "updated": "2024-01-01T00:00:01+00:00", "wall_seconds": 1.0},
                "runs": entries}
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=2)


def exact_sweep(out):
    """The sweep of checks 1-5 (61 strobes, cycles 0..60; window = 13 strobes, cycles 48..60)."""
    cycles = range(61)
    bed_rows = 12  # samples in rows iy < 12: y < 60 = 30 d

    def layer_field(seed):
        return (lambda ix, iy: 0.1 * seed,                             # vx
                lambda ix, iy: -1.0 if ix < 2 or ix >= NX - 2 else 0.5,  # vy: a downward layer of 2 bins
                lambda ix, iy: (seed + 1) if iy < bed_rows else 0)     # samples

    runs = []
    for s, o in zip(range(1, 6), OFFSETS):
        # Gamma 1.2: a ramp of 0.4 / cycle from 2 to 12 (cycle 25), then a plateau: rise 10, half at 12.5.
        runs.append({"gamma": 1.2, "seed": s, "heights": [2 + 0.4 * min(c, 25) + o for c in cycles],
                     "surfaces": [30.0] * 61, "field": layer_field(s), "bed": (0.80 + 0.01 * s, 3.0 + 0.1 * s),
                     "final_state": [(10.0, 5.0, 0.9), (20.0, 5.0, 1.1), (30.0, 5.0, 1.0), (50.0, 5.0, 1.0),
                                     (40.0 + s, 30.0, 3.15)], "torn": s == 3})
        # Gamma 0.85: still rising at 0.3 / cycle deep in the bed: not stopped.
        runs.append({"gamma": 0.85, "seed": s, "heights": [2 + 0.3 * c + o for c in cycles],
                     "surfaces": [60.0] * 61, "bed": (0.82, 3.5)})
        # Gamma 1.5: rising at 0.3 / cycle but 1.5 d below the surface: stopped (at the surface).
        runs.append({"gamma": 1.5, "seed": s, "heights": [2 + 0.3 * c + o for c in cycles],
                     "surfaces": [2 + 0.3 * c + o + 1.5 for c in cycles]})
        # Gamma 1.0: a rise below 1 d: no rise time; stopped (flat).
        runs.append({"gamma": 1.0, "seed": s, "heights": [2 + 0.001 * c + o for c in cycles],
                     "surfaces": [30.0] * 61})
    runs.append({"gamma": 1.2, "seed": 6, "status": "failed", "heights": [50.0] * 61, "surfaces": [30.0] * 61})
    runs.append({"gamma": 1.2, "seed": 7, "status": "interrupted", "heights": [2 + 0.4 * min(c, 25) for c in range(30)],
                 "surfaces": [30.0] * 30, "field": layer_field(7)})
    write_sweep(out, runs)


def roll_field(gamma, frictional, seed):
    """A plausible convection roll: down along the walls, up in the centre, stronger at larger Gamma."""
    amp = max(gamma - 0.9, 0.0) * (1.0 if frictional else 0.3) * (1 + 0.05 * seed) * 0.02
    xs = [(i + 0.5) / NX for i in range(NX)]

    def vy(ix, iy):
        return amp * math.cos(2 * math.pi * xs[ix]) * -1.0

    def vx(ix, iy):
        return amp * 0.5 * math.sin(2 * math.pi * xs[ix]) * math.cos(math.pi * iy / 12)

    return vx, vy, (lambda ix, iy: (200 + 10 * seed) if iy < 12 else (20 if iy == 12 else 0))


def plot_study(study):
    """A two-wall-type study of 7 Gammas x 5 seeds with plausible curves (for the plot smoke test)."""
    gammas = [0.85, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
    rng = random.Random(5)
    variants = {}
    for walls in ("frictional", "frictionless"):
        fr = walls == "frictional"
        runs = []
        for g in gammas:
            for s, o in zip(range(1, 6), OFFSETS):
                rate = max(g - 0.9, 0.0) * (1.0 if fr else 0.25) * rng.uniform(0.6, 1.4)
                top = 25 + o
                hs = [min(2 + o + rate * c, top) + rng.gauss(0, 0.3) for c in range(61)]
                runs.append({"gamma": g, "seed": s, "heights": hs, "surfaces": [28.0 + 0.5 * g] * 61,
                             "field": roll_field(g, fr, s), "bed": (0.82 + 0.002 * s, 3.6 + 0.02 * s),
                             "final_state": [(10.0, 5.0, 0.95), (20.0, 5.0, 1.05), (40.0 + o, 2 * hs[-1], 3.15)]})
        name = f"kn1000_{walls}"
        fixed = {} if fr else {"walls.left.friction": 0, "walls.right.friction": 0}
        write_sweep(os.path.join(study, name), runs, fixed)
        variants[name] = {"walls": walls, "kn": 1000, "dir": name}
    with open(os.path.join(study, "study.json"), "w") as f:
        json.dump({"variants": variants, "commit": "0" * 40, "wall_seconds": 1.0}, f)


FAKE_GRAINFLOW = r'''#!{python}
"""A stand-in for grainflow: writes summary.json, strobe.csv and strobe_field.csv."""
import json, math, os, sys
if sys.argv[1:] == ["--version"]:
    print("grainflow 0.0.0-fake")
    sys.exit(0)
args = sys.argv[1:]
out = args[args.index("--out") + 1]
sets = dict(b.split("=", 1) for a, b in zip(args, args[1:]) if a == "--set")
gamma, seed = float(sets["shaking.gamma"]), int(sets["particles.seed"])
steps = int(sets["simulation.steps"])
frictionless = sets.get("walls.left.friction") == "0" and sets.get("walls.right.friction") == "0"
os.makedirs(out, exist_ok=True)
cycles = (steps - 8000) // 2500
rate = (gamma - 1.0) * (0.2 if frictionless else 1.0) + 0.01 * seed
with open(os.path.join(out, "strobe.csv"), "w") as f:
    f.write("# grainflow run_id abc\ncycle,step,time,phase,floor_y,intruder_height,surface_height,intruder_depth,contacts,kinetic_energy\n")
    for c in range(cycles + 1):
        h = 2 + rate * c
        f.write(f"{{c}},{{8000 + 2500 * c}},{{c * 16.68}},0.25,0,{{h}},30,{{30 - h}},4000,0.1\n")
for name in ("strobe_field.csv", "convection.csv"):
    with open(os.path.join(out, name), "w") as f:
        f.write("ix,iy,x,y,vx,vy,samples\n")
        for iy in range(6):
            for ix in range(4):
                f.write(f"{{ix}},{{iy}},{{10 + 20 * ix}},{{12.5 + 25 * iy}},0,{{-0.01 if ix in (0, 3) else 0.01}},{{100 if iy < 3 else 0}}\n")
json.dump({{"status": "ok", "grainflow_version": "0.0.0-fake", "steps": steps, "dt": 0.00667, "state_hash": "f" * 16,
           "intruder_height": 2 + rate * cycles, "shaking": {{"gamma": gamma, "period": 16.68}},
           "settled_bed": {{"step": 8000, "time": 53.4, "packing_fraction": 0.8, "coordination": 3.5,
                           "surface_height": 30.0, "kinetic_energy": 0.0}}}}, open(os.path.join(out, "summary.json"), "w"))
'''


# -- checks ---------------------------------------------------------------------------------------
def close(a, b, tol=1e-12):
    return a is not None and b is not None and abs(a - b) <= tol


def allclose(a, b, tol=1e-12):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol))


def check_exact(ens, out):
    sweep = ens.load_sweep(out, "exact")
    check(sweep["walls"] == "frictional", "walls inferred: frictional (no frictionless override)")
    ex = {e["name"]: e for e in sweep["excluded"]}
    check(set(ex) == {"gamma-1.2_seed-6", "gamma-1.2_seed-7"}, f"failed and interrupted runs left out: {sorted(ex)}")
    res = ens.aggregate_sweep(sweep)
    groups = {g["gamma"]: g for g in res["groups"]}
    check(sorted(groups) == [0.85, 1.0, 1.2, 1.5], f"grouped by Gamma: {sorted(groups)}")
    check(all(g["n"] == 5 and sorted(g["seeds"]) == [1, 2, 3, 4, 5] for g in groups.values()),
          "5 seeds per group (seeds 1-5)")
    check([g["gamma"] for g in res["groups"]] == [0.85, 1.0, 1.2, 1.5], "groups in Gamma order")

    g = groups[1.2]
    pc = g["per_cycle"]
    c = np.arange(61)
    check(pc["cycle"] == list(range(61)) and pc["n_cycles"] == 61 and pc["most_cycles"] == 61,
          "61 common cycles (the torn row of seed 3 skipped)")
    check(allclose(pc["intruder_height"]["mean"], 2 + 0.4 * np.minimum(c, 25)), "per-cycle mean height, 1e-12")
    check(allclose(pc["intruder_height"]["se"], np.full(61, SE)), f"per-cycle SE of the height = {SE:.6f}, 1e-12")
    check(allclose(pc["intruder_depth"]["mean"], 28 - 0.4 * np.minimum(c, 25)), "per-cycle mean depth, 1e-12")
    check(allclose(pc["intruder_depth"]["se"], np.full(61, SE)), "per-cycle SE of the depth, 1e-12")
    for m in g["per_run"]:
        o = OFFSETS[m["seed"] - 1]
        if not (m["window"] == 13 and close(m["window_cycles"], 12.0) and m["stopped"] and close(m["h0"], 2 + o)
                and close(m["h_s"], 12 + o, 1e-12) and close(m["rise"], 10.0, 1e-12)
                and close(m["rise_time"], 12.5, 1e-9) and close(m["surface"], 30.0)):
            fail(f"Gamma 1.2 seed {m['seed']}: {m}")
    check(True, "plateau runs: window 13 strobes / 12 cycles, stopped, h_s = 12 + o, rise 10, rise time 12.5")
    check(close(g["rise"]["mean"], 10.0) and g["rise"]["n"] == 5, "group rise 10")
    check(close(g["rise_time"]["mean"], 12.5, 1e-9) and g["rise_time"]["k"] == 5, "group rise time 12.5 (5 of 5)")
    st = g["stationary_height"]
    check(close(st["mean"], 12.0) and close(st["se"], SE) and st["k"] == 5 and st["of"] == 5,
          "stationary height 12 ± sqrt(0.005) (5 of 5 stopped)")
    check(close(g["packing_fraction"]["mean"], 0.83) and close(g["packing_fraction"]["se"], math.sqrt(0.00025 / 5)),
          "settled packing fraction 0.83 ± sqrt(0.00005)")
    check(close(g["coordination"]["mean"], 3.3) and close(g["coordination"]["se"], math.sqrt(0.025 / 5)),
          "settled coordination 3.3 ± sqrt(0.005)")
    check(close(g["final_surface_height"]["mean"], 30.0), "final surface height 30")

    # Fields: vx of seed s is 0.1 s with s + 1 samples; vy -1 in 2 bins along each wall, 0.5 elsewhere.
    f = g["field"]
    w = np.arange(1, 6) + 1.0
    want_vx = float((w * 0.1 * np.arange(1, 6)).sum() / w.sum())
    bed = f["samples"] > 0
    check(allclose(f["samples"][bed], np.full(bed.sum(), 20.0)) and bed.sum() == 12 * NX,
          "combined samples = sum over seeds, bed rows only")
    check(allclose(f["vx"][bed], np.full(bed.sum(), want_vx)), f"sample-weighted vx = {want_vx:.6f}")
    check(allclose(f["vx"][~bed], np.zeros((~bed).sum())), "empty bins stay 0")
    check(close(g["diameter"], 2.0), "small-grain diameter 2.0 from final_state.csv (intruder excluded)")
    it = g["intruder_final"]
    check(close(it["x"], 43.0) and close(it["radius"], 3.15) and close(it["height"], 24.0),
          f"intruder final position x 43, height 12 d = 24, radius 3.15: {it}")
    wl = g["wall_layer"]
    check(wl["rows"] == 8 and wl["n"] == 16, f"wall layer over the 8 rows between 6 and 24 d, both walls ({wl['rows']})")
    check(close(wl["width_d"], 5.0) and close(wl["sd_d"], 0.0) and close(wl["left_d"], 5.0)
          and close(wl["right_d"], 5.0), f"wall layer 5.0 d (2.5 bins of 2 d) ± 0: {wl['width_d']}")
    check(close(wl["crossing_d"], (6 + 4 / 1.5) / 2, 1e-9), f"interpolated crossing {wl['crossing_d']:.4f} d")
    # The wall layer of a direct synthetic field, layer of 3 bins on the left and 1 on the right.
    field = {"nx": NX, "ny": NY, "x": (np.arange(NX) + 0.5) * 4.0, "y": (np.arange(NY) + 0.5) * 5.0,
             "samples": np.ones((NY, NX)), "vx": np.zeros((NY, NX)),
             "vy": np.where((np.arange(NX) < 3) | (np.arange(NX) >= NX - 1), -1.0, 1.0) * np.ones((NY, 1))}
    wl = ens.wall_layer_width(field, 30.0, 2.0)
    check(close(wl["left_d"], 7.0) and close(wl["right_d"], 3.0) and close(wl["width_d"], 5.0)
          and close(wl["sd_d"], math.sqrt(16 * 4 / 15)), f"asymmetric layer: left 7 d, right 3 d, sd over rows: {wl}")
    check(wl["values_d"].count(7.0) == 8, "one value per row and wall")
    field["vy"] = np.ones((NY, NX))
    wl = ens.wall_layer_width(field, 30.0, 2.0)
    check(close(wl["width_d"], 1.0) and close(wl["crossing_d"], 0.0),
          "no downward layer: half a bin to the first bin centre, crossing 0")

    g = groups[0.85]
    check(all(m["stopped"] is False for m in g["per_run"]), "still-rising runs (slope 0.3 x 12 cycles) not stopped")
    check(g["stationary_height"]["k"] == 0 and math.isnan(g["stationary_height"]["mean"]),
          "no stationary height when none stopped")
    check(all(close(m["rise"], 0.3 * 54, 1e-9) for m in g["per_run"]), "rise of the rising runs = mean of window - h0")
    check(close(g["rise_time"]["mean"], 27.0, 1e-9) and g["rise_time"]["k"] == 5, "rise time 27 of a linear run")
    check(close(g["packing_fraction"]["mean"], 0.82) and close(g["packing_fraction"]["se"], 0.0),
          "identical seeds: SE 0")
    g = groups[1.5]
    check(all(m["stopped"] and close(m["window_depth"], 1.5, 1e-9) for m in g["per_run"]),
          "rising runs 1.5 d below the surface: stopped (at the surface)")
    check(math.isnan(g["packing_fraction"]["mean"]) and g["packing_fraction"]["n"] == 0, "no settled_bed: NaN, n 0")
    g = groups[1.0]
    check(all(m["rise_time"] is None and m["stopped"] for m in g["per_run"]), "rise below 1 d: no rise time, stopped")
    check(g["rise_time"]["k"] == 0, "rise time 0 of 5")

    # allow_partial: the interrupted seed 7 (30 strobes) counts, the cycles are truncated to 30.
    res = ens.aggregate_sweep(ens.load_sweep(out, "exact", allow_partial=True))
    g = next(g for g in res["groups"] if g["gamma"] == 1.2)
    check(g["n"] == 7 and g["per_cycle"]["n_cycles"] == 30 and g["per_cycle"]["most_cycles"] == 61,
          "allow_partial: 7 runs (failed one too, it has a strobe.csv), 30 of 61 cycles")

    # Pure helpers.
    st = ens.mean_se([1.0])
    check(st["mean"] == 1.0 and math.isnan(st["se"]) and st["n"] == 1, "mean_se: SE NaN for n = 1")
    check(close(ens.ls_slope([0, 1, 2, 3], [1, 3, 5, 7]), 2.0), "least-squares slope")
    check([ens.window_size(k) for k in (2, 5, 10, 11, 61)] == [2, 2, 2, 3, 13], "window sizes")


def check_cli(out, work):
    tool = os.path.join(TOOLS, "bne_ensemble.py")
    js, md = os.path.join(work, "exact.json"), os.path.join(work, "exact.md")
    r = subprocess.run([sys.executable, tool, f"{out}:exact", "--json", js, "--markdown", md],
                       capture_output=True, text=True, timeout=120, env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    print(r.stdout + r.stderr, end="")
    check(r.returncode == 0, f"bne_ensemble.py exits 0 (got {r.returncode})")
    with open(js) as f:
        data = json.load(f)  # strict JSON: NaN written as null
    check(data[0]["label"] == "exact" and len(data[0]["groups"]) == 4, "JSON: one sweep, 4 groups")
    g = next(g for g in data[0]["groups"] if g["gamma"] == 0.85)
    check(g["stationary_height"]["mean"] is None, "JSON: NaN as null")
    with open(md, encoding="utf-8") as f:
        text = f.read()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln]
    check(len(rows) == 5 and "Γ" in rows[0], f"Markdown: header and 4 rows ({len(rows)})")
    check("| 1.2 | 5 | 60 | 10.00 ± 0.00 | 12.5 ± 0.0 (5 of 5) | 12.00 ± 0.07 (5 of 5 stopped) |" in text,
          "Markdown row of Gamma 1.2")
    check("— (0 of 5 stopped)" in text and "(0 of 5)" in text, "Markdown: none stopped / no rise time")
    check("gamma-1.2_seed-6 (status failed)" in text, "Markdown lists the excluded runs")
    r = subprocess.run([sys.executable, tool, os.path.join(work, "nonexistent"), "--json", js],
                       capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    check(r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "no such directory" in r.stderr,
          f"a missing directory: exit 2, one line ({r.stderr.strip()})")
    r = subprocess.run([sys.executable, tool, f"{out}:x:sideways"], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    check(r.returncode == 2 and "frictional or frictionless" in r.stderr, "a bad WALLS: exit 2")


def check_plots(work):
    study = os.path.join(work, "study")
    plot_study(study)
    tool = os.path.join(TOOLS, "plot_bne.py")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    figs = os.path.join(work, "figures")
    r = subprocess.run([sys.executable, tool, study, "--out", figs, "--dpi", "120"], capture_output=True, text=True,
                       timeout=300, env=env)
    print(r.stdout + r.stderr, end="")
    check(r.returncode == 0, f"plot_bne.py STUDY_DIR exits 0 (got {r.returncode})")
    for name in ("fig5.png", "fig5_depth.png", "rise.png", "convection.png"):
        with open(os.path.join(figs, name), "rb") as f:
            check(f.read(8) == b"\x89PNG\r\n\x1a\n", f"{name} is a PNG")
    with open(os.path.join(figs, "ensemble.md"), encoding="utf-8") as f:
        text = f.read()
    check(text.count("| 1.5 | 5 |") == 2 and "frictionless side walls" in text, "ensemble.md: both wall types")
    with open(os.path.join(figs, "ensemble.json")) as f:
        data = json.load(f)
    check([v["walls"] for v in data] == ["frictional", "frictionless"] and all(len(v["groups"]) == 7 for v in data),
          "ensemble.json: frictional first, 7 Gammas each")
    figs2 = os.path.join(work, "figures_variant")
    r = subprocess.run([sys.executable, tool, "--variant", os.path.join(study, "kn1000_frictional") + ":fr:frictional",
                        "--variant", os.path.join(study, "kn1000_frictionless") + ":fl:frictionless",
                        "--out", figs2, "--dpi", "80", "--gammas", "1.1,1.4"], capture_output=True, text=True,
                       timeout=300, env=env)
    check(r.returncode == 0 and all(os.path.isfile(os.path.join(figs2, n)) for n in
                                    ("fig5.png", "fig5_depth.png", "rise.png", "convection.png")),
          "plot_bne.py --variant writes the four PNGs")
    r = subprocess.run([sys.executable, tool, "--variant", study + "::frictional"], capture_output=True, text=True,
                       timeout=60, env=env)
    check(r.returncode == 2 and r.stderr.startswith("plot_bne: "), f"no manifest / no --out: exit 2 ({r.stderr.strip()})")


def check_study(work):
    fake = os.path.join(work, "fake_grainflow")
    with open(fake, "w") as f:
        f.write(FAKE_GRAINFLOW.format(python=sys.executable))
    os.chmod(fake, 0o755)
    study = os.path.join(work, "driven")
    cmd = [sys.executable, os.path.join(TOOLS, "bne_study.py"), study, "--grainflow", fake, "--config",
           os.path.join(SRC, "samples", "brazil_nut.toml"), "--seeds", "2", "--gammas", "1.2,1.5", "--cycles", "3",
           "--jobs", "2"]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    print(r.stdout + r.stderr, end="")
    check(r.returncode == 0, f"bne_study.py with a fake grainflow exits 0 (got {r.returncode})")
    with open(os.path.join(study, "study.json")) as f:
        st = json.load(f)
    check(st["variants"] == {"kn1000_frictional": {"walls": "frictional", "kn": 1000.0, "dir": "kn1000_frictional"},
                             "kn1000_frictionless": {"walls": "frictionless", "kn": 1000.0,
                                                     "dir": "kn1000_frictionless"}}, "study.json variants")
    check(st["status"] == "ok" and st["steps"] == 8000 + 3 * 2500 and isinstance(st["wall_seconds"], float),
          f"study.json: ok, {st['steps']} steps, wall seconds")
    check(st["commit"] is None or len(st["commit"]) == 40, f"study.json: commit {st['commit']}")
    with open(os.path.join(study, "kn1000_frictionless", "manifest.json")) as f:
        m = json.load(f)
    check(len(m["runs"]) == 4 and all(run["status"] == "ok" for run in m["runs"]), "4 runs ok per wall type")
    check(m["sweep"]["fixed"].get("walls.left.friction") == 0 and m["sweep"]["fixed"].get("walls.right.friction") == 0
          and m["sweep"]["fixed"].get("output.vtk") is False, "frictionless side walls, no VTK")
    check(sorted(m["sweep"]["axes"]) == ["particles.seed", "shaking.gamma"], "axes Gamma and seed")
    for name in ("fig5.png", "fig5_depth.png", "rise.png", "convection.png", "ensemble.md", "ensemble.json"):
        check(os.path.isfile(os.path.join(study, "figures", name)), f"figures/{name}")
    r = subprocess.run(cmd + ["--no-plots"], capture_output=True, text=True, timeout=300, env=env)
    check(r.returncode == 0 and r.stderr.count("already done, skipped") == 8, "second invocation skips the 8 runs")


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    if np is None:
        print("SKIP: this Python has no numpy (use /usr/bin/python3)")
        return SKIP
    work = os.path.abspath(sys.argv[1])
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    sys.path.insert(0, TOOLS)
    import bne_ensemble as ens

    out = os.path.join(work, "exact")
    exact_sweep(out)
    check_exact(ens, out)
    check_cli(out, work)
    if not has_matplotlib(sys.executable):
        print("SKIP: no matplotlib (apt-get install python3-matplotlib): plots not checked")
        return SKIP
    check_plots(work)
    check_study(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
