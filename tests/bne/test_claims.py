#!/usr/bin/env python3
"""Unit check of tools/bne_claims.py on hand-made ensemble aggregates (ctest label `unit`):

    test_claims.py WORK_DIR

Each claim's rule (see the tool's docstring) is exercised on both sides of its threshold:
(a) a seed rising 1.2 d breaks "no rise" although the mean is 0.3 d; (b) a rise of 3 ± 1.1 d
is not clearly above 1 d, 3 ± 0.9 d is; (c) ascent speeds 3 d / (2 x 10 cycles) against
3 d / (2 x 20 cycles) are faster, widely spread rise times are not resolved, seeds without a
rise count as speed 0; (d) final heights 9 ± 0.5 vs 5 ± 0.5 hold, 5 vs 9 does not. The CLI
writes the Markdown and exits 2 on a missing file. Standard library only.
"""

import json
import os
import subprocess
import sys

sys.dont_write_bytecode = True
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "tools"))
sys.path.insert(0, HERE)
import bne_claims  # noqa: E402
from bne_common import check  # noqa: E402

def stat(mean, se, k=None, of=5):
    s = {"mean": mean, "se": se, "n": 5}
    if k is not None:
        s.update(k=k, of=of)
    return s


def group(gamma, rise, rise_time, finals, seed_rises=None, seed_times=None):
    rises = seed_rises or [rise["mean"]] * len(finals)
    times = seed_times or [rise_time.get("mean")] * len(finals)
    runs = [{"h_s": h, "rise": r, "rise_time": t, "stopped": True} for h, r, t in zip(finals, rises, times)]
    return {"gamma": gamma, "n": 5, "rise": rise, "rise_time": rise_time, "per_run": runs,
            "per_cycle": {"n_cycles": 60}}


def variants(fric, fless):
    return [{"walls": "frictional", "groups": fric}, {"walls": "frictionless", "groups": fless}]


def ok(cond, what):
    check(cond, what)  # exits 1 on a failure


def main():
    work = sys.argv[1] if len(sys.argv) > 1 else "/tmp/test_claims"
    os.makedirs(work, exist_ok=True)
    none = stat(None, None, k=0)
    low = [1.0, 1.1, 1.2, 1.3, 1.4]
    fric = [group(0.85, stat(0.3, 0.2), none, low, seed_rises=[0.0, 0.1, 0.2, 0.0, 1.2]),
            group(1.2, stat(3.0, 0.9), stat(10.0, 1.0, k=5), [8.5, 8.75, 9.0, 9.25, 9.5]),
            group(1.5, stat(3.0, 1.1), stat(10.0, 4.0, k=5), [4.5, 4.75, 5.0, 5.25, 5.5],
                  seed_times=[5.0, 10.0, 15.0, 30.0, 60.0])]
    fless = [group(0.85, stat(0.1, 0.05), none, low, seed_rises=[0.1, 0.0, 0.2, 0.1, 0.1]),
             group(1.2, stat(3.0, 0.9), stat(20.0, 2.0, k=5), [4.5, 4.75, 5.0, 5.25, 5.5]),
             group(1.5, stat(3.0, 0.9), stat(14.0, 4.0, k=5), [8.5, 8.75, 9.0, 9.25, 9.5],
                   seed_times=[6.0, 10.0, 15.0, 30.0, 60.0])]
    r = bne_claims.evaluate(variants(fric, fless))
    a = {x["walls"]: x["holds"] for x in r["a"]["rows"]}
    ok(a == {"frictional": False, "frictionless": True}, f"(a) per wall type: {a}")
    ok(r["a"]["verdict"] == "does not hold", "(a) overall: a seed rising 1.2 d breaks it")
    b = {x["gamma"]: x["verdict"] for x in r["b"]["rows"]}
    ok(b == {1.2: "holds", 1.5: "does not hold"}, f"(b) 3 +- 0.9 holds, 3 +- 1.1 does not: {b}")
    ok(r["b"]["verdict"].startswith("holds at Γ = 1.2"), f"(b) overall: {r['b']['verdict']}")
    c = {x["gamma"]: x["verdict"] for x in r["c"]["rows"]}
    ok(c == {1.2: "holds", 1.5: "not resolved"},
       f"(c) speed 3/(2*10) vs 3/(2*20) holds, two spread-out sets of times unresolved: {c}")
    sp = bne_claims.speed(fric[1])
    ok(abs(sp["mean"] - 0.15) < 1e-12 and sp["se"] < 1e-12 and sp["rose"] == 5, f"(c) speed of 3 d in 2 x 10 cycles: {sp}")
    d = {x["gamma"]: x["verdict"] for x in r["d"]["rows"]}
    ok(d == {1.2: "holds", 1.5: "does not hold"}, f"(d) 9 vs 5 holds, 5 vs 9 does not: {d}")
    fh = bne_claims.final_height(fric[1])
    ok(abs(fh["mean"] - 9.0) < 1e-12 and abs(fh["se"] - (0.3952847075210474 / 5 ** 0.5)) < 1e-12,
       f"(d) final height mean and SE over the seeds: {fh}")
    # No frictionless seed rose: speed 0 for each, so the rising frictional seeds are faster.
    for r in fless[1]["per_run"]:
        r["rise_time"] = None
    c2 = bne_claims.evaluate(variants(fric, fless))["c"]["rows"][0]
    ok(c2["verdict"] == "holds" and c2["frictionless"]["mean"] == 0.0, f"(c) no frictionless rise: {c2['verdict']}")
    for r in fric[1]["per_run"][2:]:
        r["rise_time"] = None  # 2 of 5 rose: speeds 0.15, 0.15, 0, 0, 0 (mean 0.06, SE 0.0367)
    c3 = bne_claims.evaluate(variants(fric, fless))["c"]["rows"][0]["verdict"]
    ok(c3 == "not resolved", f"(c) 2 of 5 frictional seeds rose, none frictionless: {c3}")
    # CLI
    path = os.path.join(work, "ens.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(variants(fric, fless), f)
    tool = os.path.join(os.path.dirname(os.path.dirname(HERE)), "tools", "bne_claims.py")
    md = os.path.join(work, "claims.md")
    p = subprocess.run([sys.executable, tool, "--study", f"k_n = 1000={path}", "--markdown", md],
                       capture_output=True, text=True)
    ok(p.returncode == 0 and os.path.exists(md) and "(c) faster with frictional walls" in open(md).read(),
       f"CLI writes the table (rc {p.returncode}, {p.stderr.strip()})")
    p = subprocess.run([sys.executable, tool, "--study", "x=" + os.path.join(work, "missing.json")],
                       capture_output=True, text=True)
    ok(p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "missing.json" in p.stderr,
       f"CLI: a missing file is one line and exit 2 ({p.returncode}, {p.stderr.strip()})")
    print("test_claims: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
