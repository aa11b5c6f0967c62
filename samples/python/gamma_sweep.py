#!/usr/bin/env python3
"""A Gamma sweep of a small Brazil-nut box: the intruder's height against the number of cycles
for three accelerations, plotted with matplotlib to gamma_sweep.png.
    PYTHONPATH=build/python /usr/bin/python3 samples/python/gamma_sweep.py"""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import grainflow

fig, ax = plt.subplots(figsize=(3.35, 2.6), dpi=200)
for gamma in (0.85, 1.2, 1.5):
    cfg = grainflow.Config.from_toml("samples/brazil_nut.toml", [
        "output.vtk=false", "particles.count=600", "box.width=40.0", "shaking.gamma=%g" % gamma])
    sim = grainflow.Simulation(cfg)
    t, h = [], []
    sim.run(8000 + 10 * 2500, every=500,
            callback=lambda s: (t.append(s.time), h.append(s.observe()["intruder_height"])))
    ax.plot(t, h, label="Gamma = %g" % gamma)
ax.set_xlabel("time (time units)", fontsize=9)
ax.set_ylabel("intruder height (mean diameters)", fontsize=9)
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig("gamma_sweep.png")
print("wrote gamma_sweep.png")
