#!/usr/bin/env python3
"""Smoke test of tools/bench.py: `all` on a 200-grain bed, 50 steps, 1 repeat, no peer.

usage: test_bench_smoke.py GRAINFLOW_BINARY WORK_DIR
"""
import csv
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
BENCH = os.path.join(os.path.dirname(os.path.dirname(HERE)), "tools", "bench.py")
STAGES = ["predict_s", "detect_s", "forces_s", "correct_s", "neighbours_s"]
VARIANTS = ["tbb:auto", "tbb:simple", "tbb:static", "tbb:affinity", "openmp:static", "openmp:dynamic", "openmp:guided"]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what)


def rows(path):
    with open(path) as f:
        lines = f.readlines()
    comments = [l for l in lines if l.startswith("#")]
    return comments, list(csv.DictReader(l for l in lines if not l.startswith("#")))


def has_columns(path, cols):
    comments, rs = rows(path)
    check(len(rs) > 0, "%s has rows" % path)
    missing = [c for c in cols if rs and c not in rs[0]]
    check(not missing, "%s lacks columns %s" % (path, missing))
    header = "".join(comments)
    for key in ("cpu", "compiler", "flags", "version", "date", "load_start"):
        check("# %s:" % key in header, "%s header names %s" % (path, key))
    return rs


def main():
    grainflow, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    out = os.path.join(work, "out")
    cmd = [sys.executable, BENCH, "all", "--grainflow", grainflow, "--out", out, "--cache", os.path.join(work, "cache"),
           "--grains", "200", "--scaling-grains", "100,200", "--peer-grains", "200", "--memory-grains", "200",
           "--steps", "50", "--scaling-steps", "50", "--scaling-min-particle-steps", "0", "--memory-steps", "20",
           "--brazil-steps", "50", "--shaken-steps", "20",
           "--repeats", "1", "--warmup", "0", "--peer", "none", "--threads", "1,2", "--no-plots",
           "--scaling-all-pairs-max", "0", "--scaling-verlet-list-max", "0"]
    t0 = time.time()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    took = time.time() - t0
    print(r.stdout[-3000:])
    check(r.returncode == 0, "bench.py all exit code %d" % r.returncode)
    if r.returncode != 0:
        return 1
    print("bench.py all took %.1f s" % took)

    prof = has_columns(os.path.join(out, "profile.csv"), ["grains", "detector", "steps"] + STAGES +
                       ["wall_s", "wall_min_s", "wall_max_s", "particle_steps_per_s", "rebuilds", "repeats"])
    check(sorted(p["detector"] for p in prof) == ["all-pairs", "cells", "verlet-list"], "profile has the three detectors")
    with open(os.path.join(out, "profile.md")) as f:
        md = f.read()
    for word in ("Predict states", "Detect contact", "Calculate forces", "Correct states", "List of neighbors",
                 "**machine**", "**compiler**", "**flags**", "**grainflow**", "**date**", "**load", "t_c/200"):
        check(word in md, "profile.md mentions %r" % word)

    sc = has_columns(os.path.join(out, "scaling.csv"), ["grains", "detector", "variant", "threads", "wall_s", "speedup",
                                                        "efficiency", "particle_steps_per_s"] + STAGES)
    check(sorted({s["variant"] for s in sc}) == sorted(VARIANTS + ["serial"]), "scaling covers every backend variant")
    check({s["threads"] for s in sc} == {"1", "2"}, "scaling covers threads 1 and 2")
    shaken = [s for s in sc if s.get("workload") == "shaken"]
    check(sorted({s["variant"] for s in shaken}) == sorted(VARIANTS + ["serial"]) and {s["grains"] for s in shaken} == {"2501"},
          "scaling has the shaken sample (2501 grains) for every backend variant")
    with open(os.path.join(out, "scaling.md")) as f:
        text = f.read()
        check("log-log slope" in text, "scaling.md has the slopes")
        check("## shaken sample" in text and "one state_hash" in text, "scaling.md has the shaken sample's table")
    check("slope of log(wall time) vs log(N)" in r.stdout, "slopes printed")

    has_columns(os.path.join(out, "peer.csv"), ["grains", "threads", "grainflow_pps", "peer", "ratio"])
    check(os.path.exists(os.path.join(out, "peer.md")), "peer.md written")
    check("ratio" in r.stdout, "peer prints a ratio line")
    mem = has_columns(os.path.join(out, "memory.csv"), ["grains", "maxrss_kib", "within_1gib"])
    check(mem and int(mem[0]["maxrss_kib"]) > 0, "memory measured")
    br = has_columns(os.path.join(out, "brazil.csv"), ["case", "layout", "particles", "particle_steps_per_s", "mean_contacts", "rate_loss"])
    check(sorted(b["case"] for b in br) == ["intruder", "intruder-jittered", "no-intruder", "no-intruder-jittered"],
          "brazil has the four cases")
    check(os.path.exists(os.path.join(out, "targets.md")), "targets.md written")
    check(not os.path.exists(os.path.join(out, "runs")), "run directories cleaned up")
    print("%d passed, %d failed" % (1 if not failures else 0, 1 if failures else 0))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
