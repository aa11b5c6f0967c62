#!/usr/bin/env python3
"""What a run writes explains itself (issue 14), checked on real runs:
- DIR/config.toml, the effective configuration, re-runs to the same state_hash;
- `grainflow config CONFIG` prints the effective TOML and, on a bad file, the same one line as `run`;
- a relative particles.file is found next to the configuration, not in the working directory;
- summary.json is real JSON with strings escaped (a tab in a file name survives as \\t);
- resume says which checkpoint, step and time it resumed from;
- the last VTK frame's step is the run's last step (grains.pvd ends at the final state).
usage: test_files.py GRAINFLOW SOURCE_DIR WORK_DIR"""
import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

failures = []


def check(cond, what):
    print(("ok: " if cond else "FAIL: ") + what)
    if not cond:
        failures.append(what)


def run(exe, args, cwd=None):
    p = subprocess.run([exe] + args, capture_output=True, text=True, cwd=cwd, stdin=subprocess.DEVNULL,
                       env=dict(os.environ, OMP_WAIT_POLICY="passive"))
    return p.returncode, p.stdout, p.stderr


def main():
    exe, src, work = (os.path.abspath(x) for x in sys.argv[1:4])
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    sample = os.path.join(src, "samples", "brazil_nut.toml")
    # 1. config.toml re-runs to the same hash.
    a, b = os.path.join(work, "a"), os.path.join(work, "b")
    rc, _, err = run(exe, ["run", sample, "--out", a, "--steps", "600", "--set", "shaking.start_steps=200",
                           "--set", "output.vtk=true", "--set", "output.every=250", "--quiet"])
    check(rc == 0, "sample run (%s)" % err.strip())
    rc, _, err = run(exe, ["run", os.path.join(a, "config.toml"), "--out", b, "--quiet"])
    check(rc == 0, "DIR/config.toml runs (%s)" % err.strip())
    ha = json.load(open(os.path.join(a, "summary.json")))["state_hash"]
    hb = json.load(open(os.path.join(b, "summary.json")))["state_hash"] if rc == 0 else None
    check(ha == hb, "DIR/config.toml re-runs to the same state_hash (%s, %s)" % (ha, hb))
    # 6. The last frame is the last step (600 is not on the cadence of 250).
    times = [float(d.get("timestep")) for d in ET.parse(os.path.join(a, "grains.pvd")).getroot().iter("DataSet")]
    s = json.load(open(os.path.join(a, "summary.json")))
    check(bool(times) and abs(times[-1] - s["simulated_time"]) < 1e-9,
          "the last frame is the final state (t = %s, frames %s)" % (s["simulated_time"], times))
    check(abs(times[0]) < 1e-12, "the first frame is the start state")
    # 2. grainflow config: the effective TOML; on a bad file the same line as run.
    rc, out, _ = run(exe, ["config", sample, "--set", "material.kn=2000"])
    check(rc == 0 and re.search(r"^kn = 2000(\.0)?$", out, re.M) is not None, "grainflow config shows --set values")
    bad = os.path.join(work, "bad.toml")
    with open(bad, "w") as f:
        f.write("[simulation]\nstepz = 3\n[particles]\ncount = 3\n")
    r1 = run(exe, ["config", bad])
    r2 = run(exe, ["run", bad, "--out", os.path.join(work, "bad_out")])
    check(r1[0] == r2[0] == 2 and r1[2] == r2[2] and "did you mean simulation.steps?" in r1[2],
          "config and run print the same error (%r / %r)" % (r1[2], r2[2]))
    # 3. A relative particles.file is found next to the configuration.
    sub = os.path.join(work, "sub")
    os.makedirs(sub)
    with open(os.path.join(sub, "bed.csv"), "w") as f:
        f.write("x,y,radius\n3,3,1\n6,3,1\n")
    with open(os.path.join(sub, "rel.toml"), "w") as f:
        f.write('[simulation]\nsteps = 10\n[particles]\nfile = "bed.csv"\n[box]\nwidth = 20.0\nheight = 20.0\n'
                '[output]\nvtk = false\n')
    rc, _, err = run(exe, ["run", os.path.join("sub", "rel.toml"), "--out", os.path.join(work, "rel_out"), "--quiet"],
                     cwd=work)
    check(rc == 0, "a relative particles.file is read from the config's folder (%s)" % err.strip())
    # 4. summary.json escapes a tab in the config's name.
    tabbed = os.path.join(work, "tab\there.toml")
    shutil.copy(os.path.join(sub, "rel.toml"), tabbed)
    shutil.copy(os.path.join(sub, "bed.csv"), os.path.join(work, "bed.csv"))
    out = os.path.join(work, "tab_out")
    rc, _, err = run(exe, ["run", tabbed, "--out", out, "--quiet"])
    check(rc == 0, "a config with a tab in its name runs (%s)" % err.strip())
    if rc == 0:
        check(json.load(open(os.path.join(out, "summary.json")))["config"] == tabbed, "summary.json keeps the tab")
    # 5. resume says where it resumed from.
    c = os.path.join(work, "c")
    rc, _, err = run(exe, ["run", sample, "--out", c, "--steps", "300", "--set", "output.vtk=false",
                           "--set", "output.checkpoint_every=100", "--quiet"])
    rc, _, err = run(exe, ["resume", c, "--steps", "10"])
    check(rc == 0 and re.search(r"^grainflow: resuming \S+ from checkpoint-000000000300\.gfc at step 300 \(t = [\d.]+\), "
                                r"to step 310$", err, re.M) is not None, "resume names its checkpoint: %r" % err)
    print("%d failures" % len(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
