#!/usr/bin/env python3
"""Writing into the velocity view: a settled bed, then one grain kicked upwards; prints its
height every 200 steps (the arrays are the engine's memory, no copy).
    PYTHONPATH=build/python /usr/bin/python3 samples/python/kick.py"""
import grainflow

cfg = grainflow.Config.from_toml("samples/brazil_nut.toml", ["output.vtk=false", "shaking.gamma=0"])
sim = grainflow.Simulation(cfg)
sim.run(4000)                     # let the bed settle a little
top = int(sim.positions[:, 1].argmax())
sim.velocities[top] = [0.0, 3.0]  # the kick: takes effect at the next step
sim.run(2000, every=200, callback=lambda s: print("step %5d  grain %d at height %.2f" %
                                                  (s.step_count, top, s.positions[top, 1])))
