#!/usr/bin/env python3
"""Frame cadence of `grainflow run`: every N steps, every T of simulated time, and stroboscopic
frames once per shaking cycle at a fixed phase; and always the first and the last state (the
last frame's step is the run's last step). Reads the grains.pvd times back.
Usage: test_cadence.py GRAINFLOW WORKDIR"""
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

CONFIG = """[simulation]
steps = 1000
dt = 0.002
integrator = "verlet"
[particles]
count = 40
[box]
width = 20.0
[shaking]
amplitude = 0.1
period = 0.5
start_time = 0.1
[output]
contacts = false
"""


def frame_times(exe, work, name, *sets):
    cfg = os.path.join(work, "cadence.toml")
    with open(cfg, "w") as f:
        f.write(CONFIG)
    out = os.path.join(work, name)
    args = [exe, "run", cfg, "--out", out, "--overwrite", "--quiet"]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True)
    root = ET.parse(os.path.join(out, "grains.pvd")).getroot()
    times = [float(d.get("timestep")) for d in root.iter("DataSet")]
    for d in root.iter("DataSet"):
        assert os.path.exists(os.path.join(out, d.get("file"))), d.get("file")
    return times


def main():
    exe, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    dt = 0.002
    t = frame_times(exe, work, "every", "output.every=250")
    assert t == [0.0, 250 * dt, 500 * dt, 750 * dt, 1000 * dt], t
    t = frame_times(exe, work, "interval", "output.interval=0.3")
    expect = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.0]  # and the last state, t = 1000 dt
    assert len(t) == len(expect) and all(abs(a - b) < dt for a, b in zip(t, expect)), t
    # Strobe at phase 0.25 (top of the stroke): t = 0.1 + (k + 0.25) * 0.5, first step at or after.
    t = frame_times(exe, work, "strobe", "output.strobe_phase=0.25")
    expect = [0.1 + (k + 0.25) * 0.5 for k in range(4)]  # up to t = 2
    assert abs(t[-1] - 1000 * dt) < 1e-12, t  # the last state
    strobe = t[1:-1]  # the first frame is the initial state, the last the final one
    assert t[0] == 0.0 and len(strobe) == len(expect), t
    for a, b in zip(strobe, expect):
        assert 0 <= a - b < dt + 1e-12, (a, b)
    # Started from rest (start_phase 0.75): the top of the stroke is still phase 0.25, reached
    # half a period after the start.
    t = frame_times(exe, work, "strobe_rest", "output.strobe_phase=0.25", "shaking.start_phase=0.75")
    expect = [0.1 + (k + 0.5) * 0.5 for k in range(4)]
    assert len(t[1:-1]) == len(expect), t
    for a, b in zip(t[1:-1], expect):
        assert 0 <= a - b < dt + 1e-12, (a, b)
    # No cadence at all: the first and the last state.
    t = frame_times(exe, work, "ends", "output.vtk=true")
    assert t == [0.0, 1000 * dt], t
    print("cadence ok")


if __name__ == "__main__":
    main()
