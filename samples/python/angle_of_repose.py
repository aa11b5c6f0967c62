#!/usr/bin/env python3
"""Angle of repose against rolling resistance: a column of disks collapses on a frictional floor
with no side walls; the pile's slope is fitted to the surface heights on each flank.
    PYTHONPATH=build/python /usr/bin/python3 samples/python/angle_of_repose.py [mu_r ...]"""
import math
import sys

import numpy as np

import grainflow


def pile_angle(mu_r, count=600, steps=60000):
    cfg = grainflow.Config.from_dict({
        "simulation": {"integrator": "verlet"},
        "particles": {"count": count, "polydispersity": 0.2, "layout": "random", "seed": 5},
        "material": {"law": "linear-rolling", "friction": 0.5, "rolling_friction": mu_r},
        "box": {"width": 16.0, "left": False, "right": False},
    })
    sim = grainflow.Simulation(cfg)
    sim.run(steps)
    x, y, r = sim.positions[:, 0], sim.positions[:, 1], sim.radii
    centre = float(np.median(x))
    # Surface: the highest grain top in bins of 2 radii, on each flank, from 20 % to 80 % of the
    # pile's half width (the tip and the toe are left out).
    angles = []
    for side in (-1, 1):
        d = side * (x - centre)
        half = float(d.max())
        bins = np.arange(0.2 * half, 0.8 * half, 2.0)
        xs, hs = [], []
        for b in bins:
            sel = (d >= b) & (d < b + 2.0)
            if sel.any():
                xs.append(b + 1.0)
                hs.append(float((y[sel] + r[sel]).max()))
        if len(xs) >= 3:
            slope = np.polyfit(xs, hs, 1)[0]
            angles.append(math.degrees(math.atan(-slope)))
    return float(np.mean(angles)) if angles else float("nan"), sim.observe()["kinetic"]


if __name__ == "__main__":
    values = [float(v) for v in sys.argv[1:]] or [0.0, 0.05, 0.1, 0.2]
    print("| mu_r | angle of repose (deg) | kinetic energy at the end |")
    print("|---|---|---|")
    for mu_r in values:
        a, ke = pile_angle(mu_r)
        print("| %g | %.1f | %.2e |" % (mu_r, a, ke))
