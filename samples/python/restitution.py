#!/usr/bin/env python3
"""Two disks collide head-on; their restitution against the analytic value of the
force-clamped linear dashpot (Schwager & Poschel, Granular Matter 9 (2007) 465), as a table.
    PYTHONPATH=build/python /usr/bin/python3 samples/python/restitution.py"""
import math

import numpy as np

import grainflow


def analytic(zeta):
    """Restitution of the clamped dashpot for damping ratio zeta (omega0 = 1)."""
    if zeta == 1.0:
        return math.exp(-2.0)
    if zeta < 1 / math.sqrt(2):
        w = math.sqrt(1 - zeta * zeta)
        return math.exp(-(zeta / w) * (math.pi - math.atan(2 * zeta * w / (w * w - zeta * zeta))))
    if zeta < 1:
        w = math.sqrt(1 - zeta * zeta)
        return math.exp(-(zeta / w) * math.atan(2 * zeta * w / (zeta * zeta - w * w)))
    om = math.sqrt(zeta * zeta - 1)
    return math.exp(-(zeta / om) * math.log((zeta + om) / (zeta - om)))


print("zeta  measured  analytic")
for zeta in (0.1, 0.5, 1.0):
    cfg = grainflow.Config.from_dict({
        "simulation": {"integrator": "verlet", "dt_fraction": 0.001},
        "particles": {"count": 2},
        "box": {"bottom": False, "left": False, "right": False},
        "gravity": {"vector": [0.0, 0.0]},
        "material": {"kn": 1000.0, "damping": zeta, "friction": 0.0}})
    sim = grainflow.Simulation(cfg, positions=np.array([[0.0, 0.0], [2.05, 0.0]]), radii=np.array([1.0, 1.0]),
                               velocities=np.array([[1.0, 0.0], [-1.0, 0.0]]))
    sim.run(int(1.0 / sim.dt))
    v = sim.velocities
    print("%4.1f  %8.4f  %8.4f" % (zeta, (v[1, 0] - v[0, 0]) / 2.0, analytic(zeta)))
