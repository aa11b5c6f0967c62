#!/usr/bin/env python3
"""Python module overhead (issue 18): the per-call cost of Simulation.step() above the step itself
(a one-grain system), and Simulation.run(1000) on the 10^4 benchmark bed against the CLI step
loop, interleaved. Needs the bench bed (tools/bench.py bed --grains 10000) and the build:
    PYTHONPATH=build/python /usr/bin/python3 tools/python_timing.py"""
import json
import os
import subprocess
import time

import numpy as np

import grainflow
# per-call overhead of step() on a one-grain system
cfg = grainflow.Config.from_dict({"simulation": {"integrator": "verlet"}, "particles": {"count": 1},
    "box": {"bottom": False, "left": False, "right": False}, "gravity": {"vector": [0.0, 0.0]}})
sim = grainflow.Simulation(cfg, positions=np.array([[5.0, 5.0]]), radii=np.array([1.0]))
N = 20000
t0 = time.perf_counter(); sim.run(N); t_run = time.perf_counter() - t0
t0 = time.perf_counter()
for _ in range(N): sim.step()
t_loop = time.perf_counter() - t0
print("step() loop %.2f us/call, run() %.2f us/step, overhead %.2f us/call" % (1e6*t_loop/N, 1e6*t_run/N, 1e6*(t_loop-t_run)/N))
# Python sim.run(1000) vs the CLI on the 10^4 bed, interleaved (the order alternates per round so
# that a drift of the machine's speed does not favour one side); ROUNDS=N in the environment.
bed = os.path.expanduser("~/.cache/grainflow-bench/configs/bench-n10000.toml")
ratios, tps, tcs = [], [], []


def python_run():
    c = grainflow.Config.from_toml(bed)
    s = grainflow.Simulation(c)
    t0 = time.perf_counter(); s.run(1000)
    return time.perf_counter() - t0


def cli_run():
    subprocess.run([os.environ.get("GRAINFLOW", "build/grainflow"), "run", bed, "--steps", "1000", "--out", "/tmp/pyt_cli",
                    "--overwrite", "--quiet"], check=True)
    return json.load(open("/tmp/pyt_cli/summary.json"))["wall_seconds"]


for r in range(int(os.environ.get("ROUNDS", "3"))):
    if r % 2:
        tc = cli_run(); tp = python_run()
    else:
        tp = python_run(); tc = cli_run()
    tps.append(tp); tcs.append(tc); ratios.append(tp / tc)
    print("round %d: python run(1000) %.3f s, CLI step loop %.3f s, ratio %.3f" % (r, tp, tc, tp / tc))
print("median ratio %.3f, ratio of the minima %.3f, ratio of the medians %.3f (%d rounds)" % (
    float(np.median(ratios)), min(tps) / min(tcs), float(np.median(tps)) / float(np.median(tcs)), len(ratios)))
