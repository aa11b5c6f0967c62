#!/usr/bin/env python3
"""The shaken Brazil-nut workload (issue 12): wall time of N shaken steps from the sample's
settled bed, for one or more grainflow binaries, backends and thread counts, interleaved.

    tools/bench_shaken.py --grainflow BUILD/grainflow [--grainflow OTHER/grainflow ...] \\
        [--label new --label old] [--runs serial:1,tbb:2,openmp:2] [--steps 5000] [--rounds 5] \\
        [--set KEY=VALUE ...] [--out DIR] [--markdown OUT.md]

The settled bed is the sample's state after its settling steps (shaking.start_steps of
samples/brazil_nut.toml), written once by the first binary as final_state.csv; every timed run
starts from it (particles.file, shaking.start_steps = 0, start_phase 0.75 as the sample: at rest
at the bottom of the stroke) and runs --steps steps, checkpoints and VTK off. Each round runs
every (binary, backend:threads) once, in the same order; the table gives the median and the
range of summary.json's wall_seconds (the step loop only) and the median stage seconds, the
neighbour rebuilds and the cost per rebuild (neighbours stage / rebuilds), and the speed-up of
each multi-thread run over the same binary's serial run (ratio of medians). All runs of a
binary must end with one state_hash (checked: the backends are bit-identical).

The same workload against its LAMMPS twin (tools/lammps/in.shaken, validated and timed from the
same settled bed) is `tools/bench.py shaken` (tools/gfbench/shaken.py).

Standard library only. Absolute times drift by tens of percent on a shared machine: compare
within one table.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from gfbench.common import core_round_trip

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(SRC, "samples", "brazil_nut.toml")


def run(binary, out, sets, backend, threads, steps):
    cmd = [binary, "run", SAMPLE, "--out", out, "--overwrite", "--quiet", "--steps", str(steps),
           "--backend", backend, "--threads", str(threads)]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()}")
    with open(os.path.join(out, "summary.json"), encoding="utf-8") as f:
        return json.load(f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grainflow", action="append", required=True)
    ap.add_argument("--label", action="append")
    ap.add_argument("--runs", default="serial:1,tbb:2,openmp:2")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--set", action="append", default=[], help="extra override for every timed run")
    ap.add_argument("--out")
    ap.add_argument("--markdown")
    a = ap.parse_args(argv)
    labels = a.label or [os.path.basename(os.path.dirname(os.path.abspath(b))) for b in a.grainflow]
    if len(labels) != len(a.grainflow):
        print("bench_shaken: give one --label per --grainflow", file=sys.stderr)
        return 2
    try:
        runs = [(r.split(":")[0], int(r.split(":")[1])) for r in a.runs.split(",")]
    except (IndexError, ValueError):
        print(f"bench_shaken: --runs {a.runs}: expected backend:threads,...", file=sys.stderr)
        return 2
    rtt_start = core_round_trip(a.grainflow[0])
    out = a.out or tempfile.mkdtemp(prefix="bench_shaken_")
    os.makedirs(out, exist_ok=True)
    settle = os.path.join(out, "settle")
    s = run(a.grainflow[0], settle, ["output.vtk=false", "output.checkpoint_every=0", "shaking.gamma=0"],
            "serial", 1, 8000)
    bed = os.path.join(settle, "final_state.csv")
    print(f"bench_shaken: settled bed {bed} (step {s['steps']})", file=sys.stderr)
    sets = [f'particles.file="{bed}"', "shaking.start_steps=0", "output.vtk=false", "output.checkpoint_every=0",
            "output.final_state=false"] + a.set
    res = {}
    for rnd in range(a.rounds):
        for b, label in zip(a.grainflow, labels):
            for backend, threads in runs:
                d = os.path.join(out, f"{label}_{backend}{threads}")
                sm = run(b, d, sets, backend, threads, a.steps)
                res.setdefault((label, backend, threads), []).append(sm)
                print(f"round {rnd + 1}: {label} {backend} x{threads}: {sm['wall_seconds']:.3f} s", file=sys.stderr)
    rtt_end = core_round_trip(a.grainflow[0])
    lines = [f"Shaken sample, {a.steps} steps from the settled bed, {a.rounds} interleaved rounds "
             f"(median, min..max of the step loop's wall seconds); core-to-core round trip {rtt_start} ns at "
             f"start, {rtt_end} ns at end (tools/core_latency.cpp).", "",
             "| binary | backend | threads | wall s | min..max | speed-up over serial | predict | neighbours | forces "
             "| correct | rebuilds | ms per rebuild | state_hash |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for label in labels:
        hashes = {sm["state_hash"] for (lb, _, _), v in res.items() if lb == label for sm in v}
        if len(hashes) != 1:
            print(f"bench_shaken: {label}: the runs differ in state_hash: {sorted(hashes)}", file=sys.stderr)
            return 1
        base = None
        for backend, threads in runs:
            v = res[(label, backend, threads)]
            w = [sm["wall_seconds"] for sm in v]
            med = statistics.median(w)
            if backend == "serial":
                base = med
            st = {k: statistics.median(sm["stages"][k] for sm in v) for k in v[0]["stages"]}
            rb = v[0]["neighbour_rebuilds"]
            sp = f"{base / med:.2f}x" if base and backend != "serial" else ""
            lines.append(f"| {label} | {backend} | {threads} | {med:.3f} | {min(w):.3f}..{max(w):.3f} | {sp} | "
                         f"{st['predict']:.3f} | {st['neighbours']:.3f} | {st['forces']:.3f} | {st['correct']:.3f} | "
                         f"{rb} | {1000 * st['neighbours'] / max(rb, 1):.3f} | {hashes.pop()} |")
            hashes = {v[0]["state_hash"]}
    text = "\n".join(lines) + "\n"
    if a.markdown:
        with open(a.markdown, "w", encoding="utf-8") as f:
            f.write(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
