#!/usr/bin/env python3
"""grainflow against an independent code (issue 12): `tools/bench.py shaken --no-timing` on the
shaken Brazil-nut sample, --steps shaken steps from its settled bed, against its LAMMPS twin
(tools/lammps/in.shaken). With LAMMPS's three conventions (material.lever_arm = "radius",
shaking.wall_velocity = "end_of_step", damping_per_mass) grainflow integrates the twin's
equations, and the traced kinetic energy, contacts and centre of mass must agree with LAMMPS's
closely before the trajectories diverge: kinetic energy to 2e-4 (measured 4.3e-5 in 600 steps;
docs/bench/shaken_twin.md), contacts to 0.2 % (5.9e-4), centre of mass to 1e-5 (4.3e-7). With grainflow's own conventions they must not: each of the
three moves the kinetic energy by about 1 % within 600 steps, so this fails if an option does
nothing. Skips (77) without LAMMPS (`tools/setup.sh --with-lammps`).

usage: test_shaken_twin.py GRAINFLOW_BINARY WORK_DIR [STEPS]
"""
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
BENCH = os.path.join(os.path.dirname(os.path.dirname(HERE)), "tools", "bench.py")


def main():
    grainflow, work = sys.argv[1], sys.argv[2]
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 600
    if not shutil.which("lmp"):
        print("SKIP: no lmp (tools/setup.sh --with-lammps)")
        return 77
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    out = os.path.join(work, "out")
    cmd = [sys.executable, BENCH, "shaken", "--grainflow", grainflow, "--out", out, "--cache",
           os.path.join(work, "cache"), "--steps", str(steps), "--no-timing", "--no-plots"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        print(p.stdout[-3000:], p.stderr[-3000:])
        print("FAIL: bench.py shaken exited %d" % p.returncode)
        return 1
    with open(os.path.join(out, "shaken_twin_validation.json")) as f:
        v = json.load(f)
    failures = []

    def check(cond, what):
        print(("ok: " if cond else "FAIL: ") + what)
        if not cond:
            failures.append(what)

    m = v["matched"]["lever+walls+damping"]
    check(m["kinetic"][0] < 2e-4, "with LAMMPS's conventions the kinetic energy agrees to 2e-4 at every traced step "
          "of (0, %d] (largest %.2e at step %d)" % (v["early_steps"], m["kinetic"][0], m["kinetic"][1]))
    check(m["contacts"][0] < 2e-3, "... the contacts to 0.2 %% (largest %.2e at step %d)" % tuple(m["contacts"]))
    check(m["com_y"][0] < 1e-5, "... the grains' centre of mass to 1e-5 (largest %.2e at step %d)" % tuple(m["com_y"]))
    s = v["sample"]
    check(s["kinetic"][0] > 5e-3, "with grainflow's own conventions the kinetic energy differs by more than 0.5 %% "
          "(largest %.2e at step %d)" % tuple(s["kinetic"]))
    for part in ("lever", "walls", "damping"):
        one = v["matched"][part]["kinetic"][0]
        check(one > 20 * m["kinetic"][0], "taking only '%s' leaves a difference (%.2e) far above all three's (%.2e)"
              % (part, one, m["kinetic"][0]))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
