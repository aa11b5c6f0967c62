#!/usr/bin/env python3
"""Measures the restitution of a two-disk head-on collision with grainflow for each integrator,
damping ratio and time step, next to the analytic value of the force-clamped linear dashpot
(Schwager & Poschel 2007). Usage: tools/restitution_table.py BUILD/grainflow [--zeta 1.0,0.5]
[--fractions 0.1,0.04,0.02,0.005] [--phases K]
With --phases K each cell is the mean and [min, max] over K first-touch phases within a step."""
import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile


def analytic(zeta):
    if zeta == 1.0:
        return math.exp(-2.0)
    b, w0 = zeta, 1.0
    w = math.sqrt(w0 * w0 - b * b)
    if b < w0 / math.sqrt(2):
        return math.exp(-(b / w) * (math.pi - math.atan(2 * b * w / (w * w - b * b))))
    return math.exp(-(b / w) * math.atan(2 * b * w / (b * b - w * w)))


CONFIG = """[simulation]
steps = {steps}
trace_every = {steps}
integrator = "{integrator}"
dt_fraction = {fraction}
allow_large_dt = true
[particles]
file = "{csv}"
[box]
width = 10.0
height = 10.0
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
[material]
kn = 1000.0
damping = {zeta}
[output]
vtk = false
"""


def measure(exe, tmp, integrator, zeta, fraction, phase=0.0):
    """One collision; phase in [0, 1) shifts the first touch within a time step (the initial gap
    grows by phase times the approach of one step, 2 dt at relative speed 2)."""
    csv_path = os.path.join(tmp, "two.csv")
    dt = fraction * math.pi / math.sqrt(2000.0)
    with open(csv_path, "w") as f:
        f.write("x,y,radius,vx,vy\n3,5,1,1,0\n%.17g,5,1,-1,0\n" % (6.0 + phase * 2.0 * dt))
    cfg = os.path.join(tmp, "two.toml")
    steps = int(3.0 / (fraction * math.pi / math.sqrt(2000.0)))  # 3 time units
    with open(cfg, "w") as f:
        f.write(CONFIG.format(steps=steps, integrator=integrator, fraction=fraction, csv=csv_path, zeta=zeta))
    out = os.path.join(tmp, "run")
    subprocess.run([exe, "run", cfg, "--out", out, "--overwrite", "--quiet"], check=True)
    with open(os.path.join(out, "final_state.csv")) as f:
        rows = list(csv.DictReader(f))
    return (float(rows[1]["vx"]) - float(rows[0]["vx"])) / 2.0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("grainflow")
    ap.add_argument("--zeta", default="1.0")
    ap.add_argument("--fractions", default="0.1,0.04,0.02,0.005")
    ap.add_argument("--phases", type=int, default=1,
                    help="contact phases per cell: first touches spread over one step; cells show mean [min, max]")
    a = ap.parse_args()
    fractions = [float(x) for x in a.fractions.split(",")]
    print("| integrator | zeta | analytic e | " + " | ".join("dt = t_c/%g" % (1 / f) for f in fractions) + " |")
    print("|---|---|---|" + "---|" * len(fractions))
    with tempfile.TemporaryDirectory() as tmp:
        for integrator in ("gear", "verlet"):
            for zeta in (float(z) for z in a.zeta.split(",")):
                cells = []
                for f in fractions:
                    e = [measure(a.grainflow, tmp, integrator, zeta, f, k / a.phases) for k in range(a.phases)]
                    mean = sum(e) / len(e)
                    cells.append("%.4f" % mean if a.phases == 1 else "%.4f [%.4f, %.4f]" % (mean, min(e), max(e)))
                print("| %s | %g | %.4f | %s |" % (integrator, zeta, analytic(zeta), " | ".join(cells)))


if __name__ == "__main__":
    sys.exit(main())
