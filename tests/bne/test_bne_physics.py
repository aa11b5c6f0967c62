#!/usr/bin/env python3
"""Long physics check of the Brazil-nut set-up (ctest label `long`):

    test_bne_physics.py GRAINFLOW SAMPLE_TOML WORK_DIR

At Gamma = 1.5 with frictional walls the intruder rises by several diameters; at Gamma = 0.85
it does not (less than one diameter). Heights are those of the most compact bed of each cycle
(the trace row with the most grain contacts): the bed flies at Gamma = 1.5, and the height
above the floor in flight says nothing about the intruder's place in the bed.

Full form: the sample as it is (2500 grains, box 40 diameters wide), 40 cycles per run,
required rise >= 5 diameters at Gamma = 1.5 (measured 15.4; at 30 cycles only 7.3 with this
tree's rounding against 19.3 at HEAD d018091, hence 40); ~50 s per run on an idle core.
GRAINFLOW_SHORT=1: 700 grains in a box 20 diameters wide (the bed is then about as deep as
wide, ~30 diameters), 30 cycles per run, required rise >= 3 diameters; 20-40 s per run on an
idle core, 2-3 times that on a loaded one. The rise is chaotic: at 30 cycles it was 6.4, 15.0,
12.8 and 10.1 diameters for particles.seed = 42 (the sample's), 1, 2, 3 (at 20 cycles 3.0
to 10.1 diameters, hence 30; the engine at HEAD d018091 gave 4.8 at 20 cycles for seed 42). The two runs of each form run side by side (2 cores).
"""

import json
import os
import shutil
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bne_common import check, compact_heights, fail  # noqa: E402


def main():
    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    grainflow, sample, work = sys.argv[1:]
    short = os.environ.get("GRAINFLOW_SHORT", "") not in ("", "0")
    settle, per_cycle = 8000, 2500  # the sample's settling steps and period in steps
    if short:
        cycles, need = 30, 3.0
        size = ["particles.count=700", "box.width=40.0"]
    else:
        cycles, need = 40, 5.0
        size = []
    steps = settle + cycles * per_cycle
    common = size + [f"simulation.steps={steps}", "simulation.max_overlap=0.95", "output.vtk=false",
                     "output.checkpoint_every=0", "observe.convection_nx=0", "walls.friction=0.5"]
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    runs = {}
    t0 = time.monotonic()
    for gamma in ("1.5", "0.85"):
        out = os.path.join(work, f"gamma-{gamma}")
        cmd = [grainflow, "run", sample, "--out", out, "--quiet", "--set", f"shaking.gamma={gamma}"]
        for o in common:
            cmd += ["--set", o]
        log = open(os.path.join(work, f"gamma-{gamma}.log"), "w")
        runs[gamma] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), out, log)
    rise = {}
    for gamma, (proc, out, log) in runs.items():
        rc = proc.wait()
        log.close()
        if rc != 0:
            with open(log.name) as f:
                fail(f"Gamma {gamma}: grainflow exited {rc}: {f.read().strip()[-500:]}")
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        start = settle * summary["dt"]
        series = compact_heights(os.path.join(out, "trace.csv"), start, summary["shaking"]["period"])
        check(len(series) >= cycles, f"Gamma {gamma}: {len(series) - 1} cycles traced")
        h0, h1 = series[0][1], series[-1][1]
        top = max(h for _, h in series)
        rise[gamma] = h1 - h0
        print(f"Gamma {gamma}: intruder height {h0:.2f} -> {h1:.2f} diameters (highest {top:.2f}) in {cycles} cycles; "
              f"{summary['particles']} particles, {summary['wall_seconds']:.1f} s", flush=True)
    print(f"wall time {time.monotonic() - t0:.1f} s ({'short' if short else 'full'} form)")
    check(rise["1.5"] >= need, f"Gamma 1.5: the intruder rose {rise['1.5']:.2f} >= {need} diameters")
    check(abs(rise["0.85"]) < 1.0, f"Gamma 0.85: the intruder moved {rise['0.85']:+.2f} diameters, less than one")
    return 0


if __name__ == "__main__":
    sys.exit(main())
