#!/usr/bin/python3
"""The paper's four Brazil-nut claims, tested on ensemble aggregates (tools/bne_ensemble.py JSON).

    tools/bne_claims.py --study LABEL=ENSEMBLE.json [--study LABEL=ENSEMBLE.json ...] \\
        [--markdown OUT.md] [--json OUT.json]

Each ENSEMBLE.json is the `ensemble.json` that tools/plot_bne.py (or `bne_ensemble.py --json`)
writes for one study (one stiffness): a list of variants, one per wall type ("frictional" and
"frictionless" side walls), each with its groups (one per Gamma, over the seeds). LABEL names
the study in the table (e.g. "k_n = 1000").

The claims (Martins & Atman, section 3) and how each is decided; X ± SE is the ensemble mean
and its standard error over the seeds, "clearly" means by more than two combined standard
errors (sqrt(SE_1^2 + SE_2^2)):

  (a) no rise at Gamma = 0.85: for each wall type, every seed's rise (stationary-window mean
      minus the height at cycle 0) is below 1 d and the mean rise + 2 SE is below 1 d.
  (b) the intruder rises for Gamma > 1 with both wall types: at every Gamma > 1 and for both
      wall types the mean rise - 2 SE is above 1 d. Reported per Gamma; "holds" only if all do.
  (c) with frictional walls it rises faster: per Gamma > 1, the frictional ascent speed is
      clearly higher. The speed of a run is half its rise over its rise time (the mean speed
      over the first half of the rise, d per cycle; the rise time alone would compare different
      distances: a bed that rises 47 d takes longer to its half-way mark than one that rises
      9 d); a seed that did not rise (no rise time) counts as speed 0. Per Gamma: holds / does
      not hold (clearly the other way) / not resolved (within 2 SE).
  (d) it reaches a higher stationary position with frictional walls: per Gamma > 1, the final
      height (mean over the last 20 % of the cycles, every seed, stopped or not; the number of
      seeds whose rise had stopped is shown) is clearly higher with frictional walls.
  For (b)-(d) the verdict over Gamma is "holds" if it holds at every Gamma > 1, "does not hold"
  if it holds at none, else "holds at Gamma = ..." with the rest listed.

Exit 0, or 2 on a usage error (a missing file, a study without both wall types).
Standard library only.
"""

import argparse
import json
import math
import sys

ONE_D = 1.0


def combined(a, b):
    return math.sqrt((a or 0.0) ** 2 + (b or 0.0) ** 2)


def num(x):
    return x if isinstance(x, (int, float)) and not (isinstance(x, float) and math.isnan(x)) else None


def fmt(stat, digits=2):
    m, se = num(stat.get("mean")), num(stat.get("se"))
    if m is None:
        return "—"
    return f"{m:.{digits}f} ± {se:.{digits}f}" if se is not None else f"{m:.{digits}f}"


def by_walls(variants):
    out = {}
    for v in variants:
        out[v.get("walls")] = {round(float(g["gamma"]), 6): g for g in v.get("groups", [])}
    if "frictional" not in out or "frictionless" not in out:
        raise ValueError("needs a frictional and a frictionless variant")
    return out


def mean_se(values):
    """{"mean", "se", "n"} of a list: the sample mean and sd (ddof 1) / sqrt(n); None if undefined."""
    n = len(values)
    if n == 0:
        return {"mean": None, "se": None, "n": 0}
    m = sum(values) / n
    se = math.sqrt(sum((x - m) ** 2 for x in values) / (n - 1)) / math.sqrt(n) if n > 1 else None
    return {"mean": m, "se": se, "n": n}


def clearly_greater(f, s):
    """holds / does not hold / not resolved: f's mean above s's by more than 2 combined SEs."""
    if f["mean"] is None or s["mean"] is None:
        return "not resolved"
    d = f["mean"] - s["mean"]
    c = 2 * combined(f["se"], s["se"])
    return "holds" if d > c else ("does not hold" if -d > c else "not resolved")


def final_height(g):
    """Mean and SE over every seed of the window mean (h_s) of the runs."""
    hs = [r["h_s"] for r in g.get("per_run", []) if num(r.get("h_s")) is not None]
    stopped = sum(1 for r in g.get("per_run", []) if r.get("stopped"))
    return {**mean_se(hs), "stopped": stopped if hs else 0}


def claim_a(w):
    rows, ok = [], True
    for walls in ("frictional", "frictionless"):
        g = w[walls].get(0.85)
        if g is None:
            rows.append({"walls": walls, "verdict": "no data"})
            ok = False
            continue
        rises = [r["rise"] for r in g["per_run"] if num(r.get("rise")) is not None]
        r = g["rise"]
        holds = bool(rises) and max(rises) < ONE_D and (r["mean"] + 2 * (r.get("se") or 0.0)) < ONE_D
        ok = ok and holds
        cycles = g["per_cycle"].get("n_cycles")
        rows.append({"walls": walls, "rise": r, "max_seed_rise": max(rises) if rises else None,
                     "cycles": cycles, "n": g["n"], "holds": holds})
    return {"verdict": "holds" if ok else "does not hold", "rows": rows}


def overall(per_gamma):
    yes = [g for g, v in per_gamma if v == "holds"]
    if len(yes) == len(per_gamma) and per_gamma:
        return "holds"
    if not yes:
        return "does not hold"
    rest = ", ".join(f"{g:g} {v}" for g, v in per_gamma if v != "holds")
    return "holds at Γ = " + ", ".join(f"{g:g}" for g in yes) + f" ({rest})"


def gammas_above_one(w):
    return sorted(g for g in w["frictional"] if g > 1.0 and g in w["frictionless"])


def claim_b(w):
    rows, per = [], []
    for gam in gammas_above_one(w):
        cells, ok = {}, True
        for walls in ("frictional", "frictionless"):
            r = w[walls][gam]["rise"]
            cells[walls] = r
            ok = ok and num(r.get("mean")) is not None and r["mean"] - 2 * (r.get("se") or 0.0) > ONE_D
        v = "holds" if ok else "does not hold"
        rows.append({"gamma": gam, **cells, "verdict": v})
        per.append((gam, v))
    return {"verdict": overall(per), "rows": rows}


def speed(g):
    """Mean and SE over the seeds of rise / (2 rise_time), 0 for a seed without a rise time."""
    v = []
    for r in g.get("per_run", []):
        rt, rise = num(r.get("rise_time")), num(r.get("rise"))
        v.append(rise / (2.0 * rt) if rt and rise is not None and rt > 0 else 0.0)
    return {**mean_se(v), "rose": sum(1 for x in v if x > 0)}


def claim_c(w):
    rows, per = [], []
    for gam in gammas_above_one(w):
        f, s = speed(w["frictional"][gam]), speed(w["frictionless"][gam])
        v = clearly_greater(f, s)
        rows.append({"gamma": gam, "frictional": f, "frictionless": s,
                     "rise_time": {"frictional": w["frictional"][gam]["rise_time"],
                                   "frictionless": w["frictionless"][gam]["rise_time"]},
                     "verdict": v})
        per.append((gam, v))
    return {"verdict": overall(per), "rows": rows}


def claim_d(w):
    rows, per = [], []
    for gam in gammas_above_one(w):
        f, s = final_height(w["frictional"][gam]), final_height(w["frictionless"][gam])
        v = clearly_greater(f, s)
        rows.append({"gamma": gam, "frictional": f, "frictionless": s, "verdict": v})
        per.append((gam, v))
    return {"verdict": overall(per), "rows": rows}


def evaluate(variants):
    w = by_walls(variants)
    return {"a": claim_a(w), "b": claim_b(w), "c": claim_c(w), "d": claim_d(w)}


def to_markdown(results):
    out = ["| claim | " + " | ".join(label for label, _ in results) + " |",
           "|---|" + "---|" * len(results)]
    names = {"a": "(a) no rise at Γ = 0.85", "b": "(b) rise for Γ > 1, both wall types",
             "c": "(c) faster with frictional walls", "d": "(d) higher with frictional walls"}
    for k in "abcd":
        out.append(f"| {names[k]} | " + " | ".join(r[k]["verdict"] for _, r in results) + " |")
    for label, r in results:
        out += ["", f"#### {label}", "",
                "(a) rise at Γ = 0.85 (d): " + "; ".join(
                    f"{x['walls']}: {fmt(x['rise'])} (largest seed {x['max_seed_rise']:.2f}, "
                    f"{x['n']} seeds, {x['cycles']} strobed cycles)" if "rise" in x else f"{x['walls']}: no data"
                    for x in r["a"]["rows"]), "",
                "| Γ | (b) rise, frictional (d) | (b) rise, frictionless (d) | (c) ascent speed, frictional "
                "(d/cycle) | (c) ascent speed, frictionless | rise time, frictional (cycles, k of n) | "
                "rise time, frictionless | (d) final height, frictional (d, stopped) | "
                "(d) final height, frictionless | b | c | d |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|"]
        for b, c, d in zip(r["b"]["rows"], r["c"]["rows"], r["d"]["rows"]):
            def rt(x):
                return f"{fmt(x, 1)} ({x.get('k', 0)} of {x.get('of', 0)})"

            def fh(x):
                return f"{fmt(x)} ({x['stopped']} of {x['n']})"
            out.append(f"| {b['gamma']:g} | {fmt(b['frictional'])} | {fmt(b['frictionless'])} | "
                       f"{fmt(c['frictional'], 3)} | {fmt(c['frictionless'], 3)} | "
                       f"{rt(c['rise_time']['frictional'])} | {rt(c['rise_time']['frictionless'])} | "
                       f"{fh(d['frictional'])} | "
                       f"{fh(d['frictionless'])} | {b['verdict']} | {c['verdict']} | {d['verdict']} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--study", action="append", required=True, metavar="LABEL=ENSEMBLE.json")
    ap.add_argument("--markdown")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    results = []
    try:
        for spec in a.study:
            label, sep, path = spec.rpartition("=")  # the label may hold "=" (k_n = 1000)
            if not sep or not path:
                raise ValueError(f"--study {spec}: expected LABEL=ENSEMBLE.json")
            with open(path, encoding="utf-8") as f:
                results.append((label, evaluate(json.load(f))))
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        print(f"bne_claims: {e}", file=sys.stderr)
        return 2
    md = to_markdown(results)
    if a.markdown:
        with open(a.markdown, "w", encoding="utf-8") as f:
            f.write(md)
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump({label: r for label, r in results}, f, indent=1)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
