#!/usr/bin/env python3
"""Short CI check of the Brazil-nut tooling (ctest label `unit`):

    test_sweep_ci.py GRAINFLOW SOURCE_DIR WORK_DIR

1. a 2 x 2 sweep (Gamma 1.2, 1.5 x wall friction 0.5, 0) of a cut-down sample (300 grains in a
   box 15 diameters wide, 1000 settling steps, 2 cycles of 1000 steps) through tools/sweep.py,
   one job at a time, interrupted with SIGTERM once the first run has finished: exit 130, the
   first run ok, the one in progress interrupted, the rest not started, manifest.json and
   manifest.csv consistent;
2. the same command again: the finished run is skipped (its summary.json is untouched), the
   others are run, exit 0, every run ok with parameters, seed, version, exit code, wall seconds,
   intruder_height and state_hash in the manifest;
3. a run whose recorded parameters no longer match is run again; a run that fails (a bad
   override) makes the sweep exit 1 while the others finish;
4. tools/plot_fig5.py and tools/plot_convection.py write PNGs and the table (exit 77, skipped,
   if /usr/bin/python3 has no matplotlib).
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bne_common import SKIP, check, fail, has_matplotlib  # noqa: E402


def read_json(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def main():
    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    grainflow, src, work = sys.argv[1:]
    sweep_py = os.path.join(src, "tools", "sweep.py")
    sample = os.path.join(src, "samples", "brazil_nut.toml")
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    out = os.path.join(work, "sweep")
    small = ["particles.count=300", "box.width=30.0", "shaking.start_steps=1000", "shaking.period_steps=1000",
             "shaking.period=0", "simulation.steps=3000", "simulation.trace_every=50", "simulation.max_overlap=0.95",
             "output.vtk=false", "output.checkpoint_every=0", "observe.convection_nx=6", "observe.convection_ny=10"]
    cmd = [sys.executable, sweep_py, "--grainflow", grainflow, "--config", sample, "--out", out,
           "--set", "shaking.gamma=1.2,1.5", "--set", "walls.friction=0.5,0"]
    for o in small:
        cmd += ["--set", o]
    names = ["gamma-1.2_friction-0.5", "gamma-1.2_friction-0", "gamma-1.5_friction-0.5", "gamma-1.5_friction-0"]

    # 1. Interrupt after the first run.
    proc = subprocess.Popen(cmd + ["--jobs", "1"], stderr=subprocess.PIPE, text=True)
    manifest_path = os.path.join(out, "manifest.json")
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        time.sleep(0.05)
        if proc.poll() is not None:
            fail(f"the sweep ended (exit {proc.returncode}) before it could be interrupted: {proc.stderr.read()}")
        try:
            m = read_json(manifest_path)
        except (OSError, ValueError):
            continue  # not written yet (it is replaced atomically, never torn)
        st = [r["status"] for r in m["runs"]]
        if st[0] == "ok" and st[1] == "running":
            break
    else:
        fail("the first run did not finish in 300 s")
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    print(err, end="")
    check(proc.returncode == 130, f"interrupted sweep exits 130 (got {proc.returncode})")
    m = read_json(manifest_path)
    st = {r["name"]: r["status"] for r in m["runs"]}
    check([r["name"] for r in m["runs"]] == names, f"run names {list(st)}")
    check(st[names[0]] == "ok", "first run ok")
    check(st[names[1]] in ("interrupted", "ok"), f"second run interrupted ({st[names[1]]})")
    check(all(st[n] == "not started" for n in names[2:]), "the others not started")
    first_summary = os.path.join(out, names[0], "summary.json")
    first_mtime = os.stat(first_summary).st_mtime_ns
    first_hash = read_json(first_summary)["state_hash"]

    # 2. Resume: the finished run is skipped, the others run.
    r = subprocess.run(cmd + ["--jobs", "2"], capture_output=True, text=True, timeout=600)
    print(r.stderr, end="")
    check(r.returncode == 0, f"resumed sweep exits 0 (got {r.returncode})")
    check(f"{names[0]}: already done, skipped" in r.stderr, "the finished run is skipped")
    check(f"{names[1]}: started" in r.stderr, "the interrupted run is run again")
    check(os.stat(first_summary).st_mtime_ns == first_mtime, "the skipped run's summary.json is untouched")
    m = read_json(manifest_path)
    check(m["sweep"]["axes"] == {"shaking.gamma": [1.2, 1.5], "walls.friction": [0.5, 0]}, "axes in the manifest")
    check(m["sweep"]["fixed"]["particles.count"] == 300, "fixed overrides in the manifest")
    version = subprocess.run([grainflow, "--version"], capture_output=True, text=True).stdout.split()[-1]
    for run in m["runs"]:
        n = run["name"]
        summary = read_json(os.path.join(out, run["dir"], "summary.json"))
        check(run["status"] == "ok" and run["exit_code"] == 0, f"{n}: ok, exit 0")
        check(run["parameters"]["shaking.gamma"] in (1.2, 1.5) and run["parameters"]["walls.friction"] in (0.5, 0),
              f"{n}: parameters {run['parameters']}")
        check(run["seed"] == 42, f"{n}: seed {run['seed']}")
        check(run["grainflow_version"] == version == summary["grainflow_version"], f"{n}: version {version}")
        check(isinstance(run["wall_seconds"], (int, float)) and run["wall_seconds"] > 0, f"{n}: wall seconds")
        check(run["results"]["state_hash"] == summary["state_hash"], f"{n}: state_hash {summary['state_hash']}")
        check(abs(run["results"]["intruder_height"] - summary["intruder_height"]) < 1e-12, f"{n}: intruder_height")
        check(abs(summary["shaking"]["gamma"] - run["parameters"]["shaking.gamma"]) < 1e-12, f"{n}: ran at its Gamma")
    check(m["runs"][0]["results"]["state_hash"] == first_hash, "the skipped run keeps its result")
    with open(os.path.join(out, "manifest.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    check([row["name"] for row in rows] == names and all(row["status"] == "ok" for row in rows), "manifest.csv")
    hashes = {row["name"]: row["state_hash"] for row in rows}

    # 3. A changed parameter record makes a run run again (with the same result: runs are
    #    deterministic); a failing run makes the sweep exit 1 and the others still run.
    params = os.path.join(out, names[3], "sweep_params.json")
    rec = read_json(params)
    rec["overrides"] = rec["overrides"][:-1]
    with open(params, "w") as f:
        json.dump(rec, f)
    r = subprocess.run(cmd + ["--jobs", "2"], capture_output=True, text=True, timeout=600)
    check(r.returncode == 0 and f"{names[3]}: started" in r.stderr and r.stderr.count("already done") == 3,
          "a run with other recorded parameters is run again, the rest skipped")
    check(read_json(manifest_path)["runs"][3]["results"]["state_hash"] == hashes[names[3]], "rerun: same state_hash")
    bad_out = os.path.join(work, "bad")
    bad = [sys.executable, sweep_py, "--grainflow", grainflow, "--config", sample, "--out", bad_out, "--jobs", "2",
           "--set", "particles.count=300,-5", "--quiet"] + [x for o in small[1:] for x in ("--set", o)]
    r = subprocess.run(bad, capture_output=True, text=True, timeout=600)
    mb = read_json(os.path.join(bad_out, "manifest.json"))
    stb = {run["name"]: (run["status"], run["exit_code"]) for run in mb["runs"]}
    check(r.returncode == 1, f"a sweep with a failing run exits 1 (got {r.returncode})")
    check(stb == {"count-300": ("ok", 0), "count--5": ("failed", 2)}, f"failed run recorded, the other ok: {stb}")
    check("particles.count" in next(run for run in mb["runs"] if run["status"] == "failed").get("error", ""),
          "the failure's message is in the manifest")

    # 4. Plots.
    if not has_matplotlib():
        print("SKIP: /usr/bin/python3 has no matplotlib (apt-get install python3-matplotlib)")
        return SKIP
    png, table = os.path.join(work, "fig5.png"), os.path.join(work, "fig5_table.md")
    r = subprocess.run([os.path.join(src, "tools", "plot_fig5.py"), out, "--png", png, "--table", table],
                       capture_output=True, text=True, timeout=300)
    print(r.stdout + r.stderr, end="")
    check(r.returncode == 0, "plot_fig5.py exits 0")
    with open(png, "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "fig5.png is a PNG")
    with open(table, encoding="utf-8") as f:
        lines = [ln for ln in f if ln.startswith("| ") and "---" not in ln]
    check(len(lines) == 5 and "Γ" in lines[0], f"fig5 table has a header and 4 rows ({len(lines)} lines)")
    conv = os.path.join(work, "convection.png")
    r = subprocess.run([os.path.join(src, "tools", "plot_convection.py"), os.path.join(out, names[2]),
                        os.path.join(out, names[3]), "--out", conv, "--json", os.path.join(work, "convection.json")],
                       capture_output=True, text=True, timeout=300)
    print(r.stdout + r.stderr, end="")
    check(r.returncode == 0, "plot_convection.py exits 0")
    with open(conv, "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "convection.png is a PNG")
    check(len(read_json(os.path.join(work, "convection.json"))) == 2, "convection.json has both panels")
    return 0


if __name__ == "__main__":
    sys.exit(main())
