#!/usr/bin/python3
"""Ensemble statistics of a Brazil-nut study: seeds of each Gamma combined, per wall type.

    tools/bne_ensemble.py SWEEP_DIR[:LABEL[:WALLS]] [...] [--json OUT.json] [--markdown OUT.md]
        [--allow-partial]

Each SWEEP_DIR is a tools/sweep.py output directory (DIR/manifest.json plus one run directory
per run with summary.json, strobe.csv and strobe_field.csv). LABEL names it in the output
(default: the directory's name); WALLS is `frictional` or `frictionless` (default: read from the
sweep's fixed overrides: frictionless when walls.friction = 0 or walls.left.friction =
walls.right.friction = 0). Importable as a module: load_sweep, aggregate_sweep, aggregate,
to_markdown and the pure functions below (numpy).

Runs and groups
  Only runs whose manifest status is "ok" and that have a strobe.csv are used (--allow-partial:
  every run with a strobe.csv, whatever its status). The others are listed as excluded. Runs are
  grouped by every swept parameter except particles.seed (in a study: by Gamma); the seeds of a
  group are its runs.

Per cycle (per group)
  The runs' strobe rows are matched by their `cycle` number; only the cycles every run of the
  group has are kept (the output says how many cycles there are and the most any run had).
  Per cycle: n (the runs), mean and standard error SE = sd / sqrt(n), sd the sample standard
  deviation (ddof = 1), of intruder_height, intruder_depth and surface_height; SE is NaN (null
  in JSON) when n < 2.

Per run (on the run's own strobe rows, sorted by cycle, unparsable rows skipped; a repeated
cycle keeps its last row)
  h0             intruder_height of the first strobe (cycle 0, the settled bed).
  window         the last w = max(2, ceil(0.2 K)) strobes of the K strobes: the last 20 % of
                 the cycles, at least 2. Its length L (cycles) = last cycle - first cycle of it.
  h_s            stationary height = mean intruder_height over the window.
  stopped        |b| * L < 1 d, b the least-squares slope of intruder_height against cycle over
                 the window (the fitted change across the window is under one small-grain
                 diameter), OR the mean intruder_depth over the window < 2.0 d (the intruder
                 is at the surface). Undefined (null) with fewer than 2 strobes.
  rise           h_s - h0.
  rise_time      the first cycle at which intruder_height >= h0 + rise / 2, linearly
                 interpolated between that strobe and the one before; null if rise < 1 d
                 (or if the height never reaches it).
  surface        final surface height = mean surface_height over the window.
  settled bed    packing_fraction and coordination of summary.json "settled_bed".

Per group (over its seeds; mean and SE as above)
  rise           over all seeds.
  stationary_height   over the seeds that stopped (k of n reported).
  rise_time      over the seeds with a defined rise time (k of n reported).
  final_surface_height, packing_fraction, coordination: over the seeds that have them.

Convection field (per group)
  The seeds' strobe_field.csv (same grid required) are combined bin by bin weighting each seed
  by its samples: v = sum(samples * v) / sum(samples), samples = sum(samples) (v = 0 where the
  sum is 0). The box spans the grid: its side walls are half a bin outside the outer bin
  centres.
  Wall layer: over the rows whose centre height is between 20 % and 80 % of the group's mean
  final surface height, for each row and each side wall, going inward from the wall over the
  bins of that half of the box with samples > 0, the distance from the wall to the centre of
  the first bin whose combined vy >= 0 (the end of the downward layer along the wall); a row
  and wall where no such bin exists is left out. width = mean of these distances over rows and
  both walls, sd = their sample sd (ddof = 1), in small-grain diameters d. (Since the distance
  is to a bin centre, a layer of exactly k bins gives (k + 1/2) bin widths.) Also given:
  `crossing_d`, the same with the position where vy crosses 0 linearly interpolated between
  the last bin with vy < 0 and that first bin with vy >= 0 (0 when that bin is the first
  sampled bin from the wall: no downward layer; `width_d` is then half a bin).
  d = 2 x the mean radius of the small grains in final_state.csv (radii <= 2 x the median),
  averaged over the seeds; 2.0 when there is no final_state.csv.
  The intruder's final position (for the plots): x and radius of the largest particle of
  final_state.csv when it is larger than 2 x the median radius (box centre and 1.5 d
  otherwise), height = intruder_height of the last strobe x d; averaged over the seeds.

Output: --json writes everything (NaN as null); --markdown one table per sweep directory:
Gamma, n, rise, rise time (k of n), stationary height (k of n stopped), packing fraction,
coordination, wall layer, all mean ± SE. Exit status 0, 1 when no run could be used, 2 on a
usage error (a missing directory or manifest, a bad WALLS, mismatched field grids).

Needs numpy (Debian: python3-numpy, hence /usr/bin/python3).
"""

import argparse
import csv
import json
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree

import numpy as np  # noqa: E402

from run_files import read_json  # noqa: E402

SEED_KEY = "particles.seed"
GAMMA_KEY = "shaking.gamma"
STROBE_COLUMNS = ("cycle", "step", "time", "phase", "floor_y", "intruder_height", "surface_height",
                  "intruder_depth", "contacts", "kinetic_energy")
FIELD_COLUMNS = ("ix", "iy", "x", "y", "vx", "vy", "samples")
WALL_TYPES = ("frictional", "frictionless")
WINDOW_FRACTION = 0.2
STOP_CHANGE_D = 1.0     # |slope| * window length below this: stopped
SURFACE_DEPTH_D = 2.0   # mean depth over the window below this: at the surface, stopped
MIN_RISE_D = 1.0        # rise time undefined below this rise
LAYER_LO, LAYER_HI = 0.2, 0.8


# -- statistics -----------------------------------------------------------------------------------
def mean_se(values):
    """{"mean", "se", "sd", "n"} of the finite values: sample sd (ddof 1), se = sd / sqrt(n);
    mean NaN for n = 0, sd and se NaN for n < 2."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    n = len(v)
    mean = float(v.mean()) if n else math.nan
    sd = float(v.std(ddof=1)) if n >= 2 else math.nan
    return {"mean": mean, "se": sd / math.sqrt(n) if n >= 2 else math.nan, "sd": sd, "n": n}


def per_cycle_stats(matrix):
    """Rows = runs, columns = cycles -> (n, mean[], se[]) (se NaN for n < 2)."""
    m = np.asarray(matrix, dtype=float)
    n = m.shape[0]
    if n == 0:
        return 0, np.array([]), np.array([])
    mean = m.mean(axis=0)
    se = m.std(axis=0, ddof=1) / math.sqrt(n) if n >= 2 else np.full(m.shape[1], math.nan)
    return n, mean, se


def ls_slope(x, y):
    """Least-squares slope of y against x (NaN with fewer than 2 distinct x)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 2 or np.ptp(x) == 0:
        return math.nan
    xm = x - x.mean()
    return float((xm * (y - y.mean())).sum() / (xm * xm).sum())


def window_size(k):
    """Strobes in the stationary window of a run with k strobes: max(2, ceil(0.2 k)), at most k."""
    return min(k, max(2, math.ceil(WINDOW_FRACTION * k - 1e-9)))


def first_crossing(cycles, heights, target):
    """First cycle at which heights >= target, linearly interpolated; None if never."""
    for i, h in enumerate(heights):
        if h >= target:
            if i == 0:
                return float(cycles[0])
            a, b = heights[i - 1], h
            f = (target - a) / (b - a) if b != a else 1.0
            return float(cycles[i - 1] + f * (cycles[i] - cycles[i - 1]))
    return None


def run_metrics(cycles, height, depth=None, surface=None):
    """The per-run quantities of the module docstring from one run's strobe series."""
    c = np.asarray(cycles, dtype=float)
    h = np.asarray(height, dtype=float)
    k = len(c)
    out = {"strobes": k, "h0": float(h[0]) if k else None, "h_s": None, "window": None, "window_cycles": None,
           "slope": None, "window_change": None, "window_depth": None, "stopped": None, "rise": None,
           "rise_time": None, "surface": None, "final_height": float(h[-1]) if k else None}
    if k < 2:
        return out
    w = window_size(k)
    cw, hw = c[-w:], h[-w:]
    length = float(cw[-1] - cw[0])
    slope = ls_slope(cw, hw)
    h_s = float(hw.mean())
    change = abs(slope) * length if np.isfinite(slope) else math.inf
    wdepth = None
    if depth is not None:
        dw = np.asarray(depth, dtype=float)[-w:]
        dw = dw[np.isfinite(dw)]
        wdepth = float(dw.mean()) if len(dw) else None
    stopped = change < STOP_CHANGE_D or (wdepth is not None and wdepth < SURFACE_DEPTH_D)
    rise = h_s - float(h[0])
    rise_time = first_crossing(c, h, h[0] + 0.5 * rise) if rise >= MIN_RISE_D else None
    surf = None
    if surface is not None:
        sw = np.asarray(surface, dtype=float)[-w:]
        sw = sw[np.isfinite(sw)]
        surf = float(sw.mean()) if len(sw) else None
    out.update(h_s=h_s, window=int(w), window_cycles=length, slope=slope, window_change=change,
               window_depth=wdepth, stopped=bool(stopped), rise=rise, rise_time=rise_time, surface=surf)
    return out


# -- files ----------------------------------------------------------------------------------------
def read_strobe(path):
    """strobe.csv -> {column: np.array} sorted by cycle; comment lines and unparsable rows (a torn
    last line) skipped; a repeated cycle keeps its last row. Missing columns are NaN."""
    rows = {}
    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        reader = csv.DictReader(line for line in f if not line.startswith("#"))
        for r in reader:
            try:
                cyc = int(r["cycle"])
                h = float(r["intruder_height"])
            except (KeyError, TypeError, ValueError):
                continue
            vals = {"cycle": cyc, "intruder_height": h}
            bad = False
            for col in STROBE_COLUMNS[1:]:
                if col in vals:
                    continue
                v = r.get(col)
                if v is None:
                    vals[col] = math.nan
                    continue
                try:
                    vals[col] = float(v)
                except (TypeError, ValueError):
                    bad = True  # a torn row: a column cut off
                    break
            if not bad:
                rows[cyc] = vals
    keys = sorted(rows)
    out = {col: np.array([rows[k][col] for k in keys], dtype=float) for col in STROBE_COLUMNS}
    out["cycle"] = np.array(keys, dtype=int)
    if len(keys) and np.all(np.isnan(out["intruder_depth"])) and not np.all(np.isnan(out["surface_height"])):
        out["intruder_depth"] = out["surface_height"] - out["intruder_height"]
    return out


def read_field(path):
    """strobe_field.csv -> {"nx", "ny", "x" (nx), "y" (ny), "vx", "vy", "samples" (ny x nx)}."""
    cells = []
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):
            try:
                cells.append([float(r[k]) for k in FIELD_COLUMNS])
            except (KeyError, TypeError, ValueError):
                continue
    if not cells:
        raise ValueError(f"{path}: no field rows")
    a = np.array(cells)
    ix, iy = a[:, 0].astype(int), a[:, 1].astype(int)
    nx, ny = int(ix.max()) + 1, int(iy.max()) + 1
    field = {"nx": nx, "ny": ny, "x": np.full(nx, np.nan), "y": np.full(ny, np.nan)}
    for name, col in (("vx", 4), ("vy", 5), ("samples", 6)):
        m = np.zeros((ny, nx))
        m[iy, ix] = a[:, col]
        field[name] = m
    field["x"][ix] = a[:, 2]
    field["y"][iy] = a[:, 3]
    return field


def read_final_state(path):
    """(small-grain diameter, intruder (x, radius) or None) from final_state.csv, or None."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [(float(r["x"]), float(r["y"]), float(r["radius"])) for r in csv.DictReader(f)]
    except (OSError, KeyError, TypeError, ValueError):
        return None
    if not rows:
        return None
    radii = sorted(r[2] for r in rows)
    median = radii[len(radii) // 2]
    grains = [r for r in radii if r <= 2.0 * median]
    big = max(rows, key=lambda r: r[2])
    intruder = (big[0], big[2]) if big[2] > 2.0 * median else None
    return 2.0 * sum(grains) / len(grains), intruder


def infer_walls(manifest):
    """frictionless when the sweep's fixed overrides make the side walls frictionless."""
    fixed = (manifest.get("sweep") or {}).get("fixed") or {}

    def zero(key):
        v = fixed.get(key)
        try:
            return v is not None and float(v) == 0.0
        except (TypeError, ValueError):
            return False

    left = zero("walls.left.friction") or (zero("walls.friction") and "walls.left.friction" not in fixed)
    right = zero("walls.right.friction") or (zero("walls.friction") and "walls.right.friction" not in fixed)
    return "frictionless" if left and right else "frictional"


def parse_spec(spec):
    """"DIR[:LABEL[:WALLS]]" -> (dir, label or None, walls or None); DIR may contain ':' if it exists."""
    parts = spec.split(":")
    for k in range(len(parts), 0, -1):
        d = ":".join(parts[:k])
        if os.path.isdir(d):
            rest = parts[k:]
            break
    else:
        raise ValueError(f"{spec}: no such directory")
    if len(rest) > 2:
        raise ValueError(f"{spec}: expected DIR[:LABEL[:WALLS]]")
    label = rest[0] if rest and rest[0] else None
    walls = rest[1] if len(rest) > 1 and rest[1] else None
    if walls is not None and walls not in WALL_TYPES:
        raise ValueError(f"{spec}: WALLS must be frictional or frictionless, not '{walls}'")
    return d, label, walls


def load_sweep(sweep_dir, label=None, walls=None, allow_partial=False, field="strobe_field"):
    """Read a sweep directory: {"dir", "label", "walls", "runs": [run], "excluded": [...]}; each run
    holds its manifest entry, summary, strobe series, field (or None), diameter and intruder."""
    manifest = read_json(os.path.join(sweep_dir, "manifest.json"))
    if not isinstance(manifest, dict) or not isinstance(manifest.get("runs"), list):
        raise ValueError(f"{sweep_dir}/manifest.json: missing or not a sweep manifest")
    runs, excluded = [], []
    for entry in manifest["runs"]:
        name = entry.get("name") or entry.get("dir")
        d = os.path.join(sweep_dir, entry.get("dir") or name)
        status = entry.get("status")
        strobe = os.path.join(d, "strobe.csv")
        if status != "ok" and not allow_partial:
            excluded.append({"name": name, "status": status, "reason": f"status {status}"})
            continue
        if not os.path.isfile(strobe):
            excluded.append({"name": name, "status": status, "reason": "no strobe.csv"})
            continue
        series = read_strobe(strobe)
        if len(series["cycle"]) == 0:
            excluded.append({"name": name, "status": status, "reason": "no strobe rows"})
            continue
        field_path = os.path.join(d, field + ".csv")  # strobe_field.csv or convection.csv (same columns)
        fs = read_final_state(os.path.join(d, "final_state.csv"))
        summary = read_json(os.path.join(d, "summary.json")) or {}
        runs.append({
            "name": name,
            "dir": d,
            "status": status,
            "parameters": dict(entry.get("parameters") or {}),
            "seed": (entry.get("parameters") or {}).get(SEED_KEY, entry.get("seed")),
            "summary": summary,
            "series": series,
            "field": read_field(field_path) if os.path.isfile(field_path) else None,
            "diameter": fs[0] if fs else 2.0,
            "intruder": fs[1] if fs else None,
        })
    return {"dir": sweep_dir, "label": label or os.path.basename(os.path.normpath(sweep_dir)),
            "walls": walls or infer_walls(manifest), "runs": runs, "excluded": excluded,
            "axes": (manifest.get("sweep") or {}).get("axes") or {}}


# -- aggregation ----------------------------------------------------------------------------------
def group_key(parameters):
    """The swept parameters except the seed, as a sorted tuple of (key, value)."""
    return tuple(sorted((k, v) for k, v in parameters.items() if k != SEED_KEY))


def group_runs(runs):
    """[(key, [runs])], keys sorted (numbers before strings), runs in their given order."""
    groups = {}
    for r in runs:
        groups.setdefault(group_key(r["parameters"]), []).append(r)

    def order(item):
        return [(0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v)) for _, v in item[0]]

    return sorted(groups.items(), key=order)


def common_cycles(series_list):
    """The cycles every series has (sorted) and the most cycles any series has."""
    sets = [set(s["cycle"].tolist()) for s in series_list]
    common = sorted(set.intersection(*sets)) if sets else []
    return common, max((len(s) for s in sets), default=0)


def combine_fields(fields):
    """Sample-weighted combination of fields on the same grid (module docstring)."""
    fields = [f for f in fields if f is not None]
    if not fields:
        return None
    f0 = fields[0]
    for f in fields[1:]:
        if (f["nx"], f["ny"]) != (f0["nx"], f0["ny"]) or not (np.allclose(f["x"], f0["x"]) and
                                                              np.allclose(f["y"], f0["y"])):
            raise ValueError("the field grids differ between the seeds of a group")
    s = sum(f["samples"] for f in fields)
    out = {"nx": f0["nx"], "ny": f0["ny"], "x": f0["x"].copy(), "y": f0["y"].copy(), "samples": s}
    with np.errstate(invalid="ignore", divide="ignore"):
        for c in ("vx", "vy"):
            num = sum(f["samples"] * f[c] for f in fields)
            out[c] = np.where(s > 0, num / np.where(s > 0, s, 1.0), 0.0)
    return out


def wall_layer_width(field, surface_d, diameter):
    """Width of the downward layer along the side walls (module docstring), in d:
    {"width_d", "sd_d", "n", "rows", "left_d", "right_d", "crossing_d", "crossing_sd_d", "values_d"}."""
    nan = math.nan
    res = {"width_d": nan, "sd_d": nan, "n": 0, "rows": 0, "left_d": nan, "right_d": nan,
           "crossing_d": nan, "crossing_sd_d": nan, "values_d": []}
    if field is None or surface_d is None or not np.isfinite(surface_d) or field["nx"] < 2:
        return res
    x, y, vy, s = field["x"], field["y"], field["vy"], field["samples"]
    dx = float(x[1] - x[0])
    x_left, x_right = float(x[0] - dx / 2), float(x[-1] + dx / 2)
    mid = 0.5 * (x_left + x_right)
    lo, hi = LAYER_LO * surface_d * diameter, LAYER_HI * surface_d * diameter
    rows = [j for j in range(field["ny"]) if lo <= y[j] <= hi]
    left, right, cross = [], [], []
    for j in rows:
        for side, order, wall in (("left", range(field["nx"]), x_left),
                                  ("right", range(field["nx"] - 1, -1, -1), x_right)):
            prev = None
            for i in order:
                if (side == "left" and x[i] > mid) or (side == "right" and x[i] < mid):
                    break
                if s[j, i] <= 0:
                    continue
                if vy[j, i] >= 0:
                    dist = abs(float(x[i]) - wall)
                    (left if side == "left" else right).append(dist / diameter)
                    if prev is None:
                        xc = wall  # no downward bin: no layer
                    else:
                        pi, pv = prev
                        f = (0.0 - pv) / (vy[j, i] - pv)
                        xc = float(x[pi] + f * (x[i] - x[pi]))
                    cross.append(abs(xc - wall) / diameter)
                    break
                prev = (i, vy[j, i])
    vals = left + right
    res.update(rows=len(rows), n=len(vals), values_d=vals)
    if vals:
        st, sc = mean_se(vals), mean_se(cross)
        res.update(width_d=st["mean"], sd_d=st["sd"], crossing_d=sc["mean"], crossing_sd_d=sc["sd"],
                   left_d=mean_se(left)["mean"], right_d=mean_se(right)["mean"])
    return res


def fmt_gamma(g):
    """1 -> "1.0", 0.85 -> "0.85", 1.2 -> "1.2"."""
    if not isinstance(g, (int, float)):
        return str(g)
    return f"{g:.1f}" if round(g, 1) == g else f"{g:g}"


def group_label(key):
    if len(key) == 1 and key[0][0] == GAMMA_KEY:
        return f"Γ = {fmt_gamma(key[0][1])}"
    return ", ".join(f"{k}={v}" for k, v in key) or "all"


def aggregate_group(key, runs):
    """Everything of one group (module docstring)."""
    params = dict(key)
    gamma = params.get(GAMMA_KEY)
    if gamma is None:
        gamma = ((runs[0]["summary"].get("shaking") or {}).get("gamma")) if runs else None
    cycles, most = common_cycles([r["series"] for r in runs])
    per_cycle = {"cycle": cycles, "n_cycles": len(cycles), "most_cycles": most, "n": len(runs)}
    for col in ("intruder_height", "intruder_depth", "surface_height"):
        mat = []
        for r in runs:
            s = r["series"]
            idx = {c: i for i, c in enumerate(s["cycle"].tolist())}
            mat.append([s[col][idx[c]] for c in cycles])
        n, mean, se = per_cycle_stats(mat)
        per_cycle[col] = {"mean": mean, "se": se}
    per_run = []
    for r in runs:
        s = r["series"]
        m = run_metrics(s["cycle"], s["intruder_height"], s["intruder_depth"], s["surface_height"])
        bed = r["summary"].get("settled_bed") or {}
        m.update(name=r["name"], seed=r["seed"], status=r["status"],
                 packing_fraction=bed.get("packing_fraction"), coordination=bed.get("coordination"),
                 diameter=r["diameter"], period=(r["summary"].get("shaking") or {}).get("period"))
        per_run.append(m)
    n = len(runs)
    stopped = [m for m in per_run if m["stopped"]]
    timed = [m for m in per_run if m["rise_time"] is not None]
    out = {
        "key": params, "label": group_label(key), "gamma": gamma, "n": n,
        "runs": [r["name"] for r in runs], "seeds": [r["seed"] for r in runs],
        "per_cycle": per_cycle, "per_run": per_run,
        "rise": mean_se([m["rise"] for m in per_run]),
        "h0": mean_se([m["h0"] for m in per_run]),
        "stationary_height": dict(mean_se([m["h_s"] for m in stopped]), k=len(stopped), of=n),
        "rise_time": dict(mean_se([m["rise_time"] for m in timed]), k=len(timed), of=n),
        "final_surface_height": mean_se([m["surface"] for m in per_run]),
        "packing_fraction": mean_se([m["packing_fraction"] for m in per_run]),
        "coordination": mean_se([m["coordination"] for m in per_run]),
    }
    diameter = float(np.mean([r["diameter"] for r in runs])) if runs else 2.0
    periods = [m["period"] for m in per_run if m["period"]]
    out["diameter"] = diameter
    out["period"] = float(np.mean(periods)) if periods else None
    field = combine_fields([r["field"] for r in runs])
    out["field"] = field
    out["field_seeds"] = sum(1 for r in runs if r["field"] is not None)
    out["wall_layer"] = wall_layer_width(field, out["final_surface_height"]["mean"], diameter)
    # The intruder's final position (length units, height above the floor), averaged over seeds.
    xs, hs, rs = [], [], []
    for r in runs:
        s = r["series"]
        if r["intruder"]:
            xs.append(r["intruder"][0])
            rs.append(r["intruder"][1])
        elif field is not None:
            xs.append(float(field["x"][0] + field["x"][-1]) / 2)
            rs.append(1.5 * r["diameter"])
        hs.append(float(s["intruder_height"][-1]) * r["diameter"])
    out["intruder_final"] = {"x": float(np.mean(xs)) if xs else None, "height": float(np.mean(hs)) if hs else None,
                             "radius": float(np.mean(rs)) if rs else None}
    return out


def aggregate_sweep(sweep):
    """A loaded sweep (load_sweep) -> {"label", "walls", "dir", "excluded", "groups": [...]}."""
    groups = [aggregate_group(k, rs) for k, rs in group_runs(sweep["runs"])]
    return {"label": sweep["label"], "walls": sweep["walls"], "dir": sweep["dir"], "axes": sweep.get("axes", {}),
            "runs_used": len(sweep["runs"]), "excluded": sweep["excluded"], "groups": groups}


FIELDS = ("strobe_field", "convection")


def aggregate(specs, allow_partial=False, field="strobe_field"):
    """[(dir, label, walls)] -> [aggregate_sweep(...)]; field: which of the runs' fields
    (strobe_field.csv: displacement from one strobe to the next; convection.csv: the mean
    velocity over every sampled step, all phases)."""
    if field not in FIELDS:
        raise ValueError(f"field '{field}': one of {', '.join(FIELDS)}")
    return [aggregate_sweep(load_sweep(d, label, walls, allow_partial, field)) for d, label, walls in specs]


# -- output ---------------------------------------------------------------------------------------
def jsonable(obj, fields=True):
    """numpy arrays to lists, NaN / inf to None (valid JSON); fields=False drops the fields."""
    if isinstance(obj, dict):
        return {k: jsonable(v, fields) for k, v in obj.items() if fields or k != "field"}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, fields) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), fields)
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def fmt_ms(st, digits=2):
    """"mean ± SE" ("—" without a mean, "± —" without an SE)."""
    m, se = st.get("mean"), st.get("se")
    if m is None or not np.isfinite(m):
        return "—"
    if round(m, digits) == 0:
        m = 0.0  # no "-0.00"
    return f"{m:.{digits}f} ± " + (f"{se:.{digits}f}" if se is not None and np.isfinite(se) else "—")


def to_markdown(results):
    lines = []
    for v in results:
        lines.append(f"### {v['label']} ({v['walls']} side walls)")
        lines.append("")
        lines.append("| Γ | n | cycles | rise (d) | rise time (cycles) | stationary height (d) "
                     "| packing fraction | coordination | wall layer (d) |")
        lines.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for g in v["groups"]:
            gam = g["gamma"]
            gs = fmt_gamma(gam) if gam is not None else g["label"]
            pc = g["per_cycle"]
            cyc = f"{max(pc['n_cycles'] - 1, 0)}" + (f" (of {pc['most_cycles'] - 1})"
                                                     if pc["most_cycles"] != pc["n_cycles"] else "")
            rt, hs, wl = g["rise_time"], g["stationary_height"], g["wall_layer"]
            wls = "—" if not np.isfinite(wl["width_d"]) else (
                f"{wl['width_d']:.1f} ± " + (f"{wl['sd_d']:.1f}" if np.isfinite(wl["sd_d"]) else "—"))
            lines.append(f"| {gs} | {g['n']} | {cyc} | {fmt_ms(g['rise'])} | {fmt_ms(rt, 1)} ({rt['k']} of {rt['of']}) "
                         f"| {fmt_ms(hs)} ({hs['k']} of {hs['of']} stopped) | {fmt_ms(g['packing_fraction'], 3)} "
                         f"| {fmt_ms(g['coordination'], 2)} | {wls} |")
        if v["excluded"]:
            lines.append("")
            lines.append("Excluded: " + ", ".join(f"{e['name']} ({e['reason']})" for e in v["excluded"]) + ".")
        lines.append("")
    lines.append(
        "Mean ± standard error over the seeds (sample sd / √n). Heights in small-grain diameters d above the floor, "
        "strobed once per cycle at a fixed phase; cycles = strobed cycles every seed has (of the most any seed has). "
        "Rise = stationary height − height at cycle 0; stationary height = mean over the last 20 % of the cycles "
        "(at least 2), over the seeds that stopped (fitted change over that window under 1 d, or the intruder within "
        "2 d of the surface); rise time = first cycle (interpolated) at half the rise, over the seeds that rose at "
        "least 1 d. Packing fraction and coordination of the settled bed before shaking. Wall layer: distance from a "
        "side wall to the first bin centre with upward (or zero) mean motion, between 20 % and 80 % of the surface "
        "height, mean ± sd over rows and both walls.")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweeps", nargs="+", metavar="SWEEP_DIR[:LABEL[:WALLS]]")
    ap.add_argument("--json", help="write all the aggregates (with the combined fields) to this file")
    ap.add_argument("--markdown", help="write the tables to this file")
    ap.add_argument("--allow-partial", action="store_true",
                    help="also use runs that are not ok but have a strobe.csv")
    ap.add_argument("--field", default="strobe_field", choices=FIELDS,
                    help="the convection field to combine: strobe_field.csv (default) or convection.csv")
    args = ap.parse_args(argv)
    try:
        specs = [parse_spec(s) for s in args.sweeps]
        results = aggregate(specs, args.allow_partial, args.field)
    except (ValueError, OSError) as e:
        print(f"bne_ensemble: {e}", file=sys.stderr)
        return 2
    for v in results:
        for e in v["excluded"]:
            print(f"bne_ensemble: {v['label']}: {e['name']} left out ({e['reason']})", file=sys.stderr)
    md = to_markdown(results)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(jsonable(results), f, indent=1)
            f.write("\n")
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as f:
            f.write(md)
    if not args.json and not args.markdown:
        sys.stdout.write(md)
    if not any(v["runs_used"] for v in results):
        print("bne_ensemble: no usable run (status ok with a strobe.csv)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
