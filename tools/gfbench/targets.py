"""The `all` subcommand: profile, scaling, peer, memory and brazil at their default sizes (or the
given ones; --reuse keeps parts already measured), then the issue's speed targets, measured and
reported (never asserted), in targets.md."""

import os
import time

from .brazil import cmd_brazil
from .common import (ALL_PEER_GRAINS, ALL_SCALING_GRAINS, LARGE_GRAINS, MEMORY_GRAINS, PROFILE_GRAINS, PROFILE_STEPS,
                     SCALING_STEPS, cpus_for, header_lines, int_list, log, read_csv, write_md)
from .memory import cmd_memory
from .peer import cmd_peer
from .profile import cmd_profile
from .scaling import cmd_scaling


def cmd_all(ctx):
    a = ctx.args
    t0 = time.time()
    prof_grains = int_list(a.grains) if a.grains else (list(PROFILE_GRAINS) + ([LARGE_GRAINS] if a.large else []))
    scal_grains = int_list(a.scaling_grains) if a.scaling_grains else (list(ALL_SCALING_GRAINS) + ([LARGE_GRAINS] if a.large else []))
    peer_grains = int_list(a.peer_grains) if a.peer_grains else list(ALL_PEER_GRAINS)
    mem_grains = int_list(a.memory_grains) if a.memory_grains else list(MEMORY_GRAINS)
    nthreads = int_list(a.threads) if a.threads else list(range(1, len(cpus_for(1024)) + 1))
    a.threads = ",".join(map(str, nthreads))
    steps = a.steps or PROFILE_STEPS
    scal_steps = a.scaling_steps or (a.steps or SCALING_STEPS)
    log("bench all: profile %s x %d steps; scaling %s x %d steps, threads %s; peer %s; memory %s" % (
        prof_grains, steps, scal_grains, scal_steps, nthreads, peer_grains, mem_grains))
    def have(name):
        return a.reuse and os.path.exists(os.path.join(ctx.out, name))

    if have("profile.csv"):
        log("bench all: reusing profile.csv")
    else:
        cmd_profile(ctx, grains=prof_grains, steps=steps)
    if have("scaling.csv"):
        log("bench all: reusing scaling.csv")
    else:
        cmd_scaling(ctx, grains=scal_grains, threads=nthreads, steps=scal_steps)
    peer_threads = sorted(set([1, min(2, max(nthreads))]))
    if have("peer.csv"):
        peer_rows = read_csv(os.path.join(ctx.out, "peer.csv"))
        for r in peer_rows:
            r["grains"], r["threads"] = int(r["grains"]), int(r["threads"])
            for k in ("ratio", "ratio_cpu"):
                r[k] = float(r[k]) if r.get(k) else None
    else:
        peer_rows = cmd_peer(ctx, grains=peer_grains, threads=peer_threads, steps=steps, peer=a.peer)
    if have("memory.csv"):
        mem_rows = read_csv(os.path.join(ctx.out, "memory.csv"))
        for r in mem_rows:
            r["grains"], r["maxrss_mib"], r["within_1gib"] = int(r["grains"]), float(r["maxrss_mib"]), r["within_1gib"] == "True"
    else:
        mem_rows = cmd_memory(ctx, grains=mem_grains, steps=a.memory_steps)
    if have("brazil.csv"):
        losses = {r["case"]: float(r["rate_loss"]) for r in read_csv(os.path.join(ctx.out, "brazil.csv")) if r.get("rate_loss")}
    else:
        losses, _ = cmd_brazil(ctx)
    # Targets (measured and reported, never asserted).
    sources = []
    for name in ("profile.csv", "scaling.csv", "peer.csv", "memory.csv", "brazil.csv"):
        try:
            with open(os.path.join(ctx.out, name)) as f:
                meta = dict(l[2:].split(": ", 1) for l in f.read().splitlines() if l.startswith("# ") and ": " in l)
            sources.append("%s (%s, commit %s, load %s)" % (name, meta.get("date", "?").strip(), meta.get("commit", "?").strip(),
                                                             meta.get("load_start", "?").strip()))
        except OSError:
            pass
    md = header_lines(ctx.info, "grainflow speed targets (issue 6): measured in one session", [
        ("step", ctx.info["step_note"]), ("from", "; ".join(sources))])
    md.append("| target | measured | verdict |")
    md.append("|---|---|---|")
    verdicts = []

    def add(target, measured, ok, margin):
        v = ("met" if ok else "MISSED") + (" (%s)" % margin if margin else "")
        md.append("| %s | %s | %s |" % (target, measured, v))
        verdicts.append("%s: %s -> %s" % (target, measured, v))

    by = {(r["grains"], r["threads"]): r for r in peer_rows}
    for n in peer_grains:
        r1 = by.get((n, 1))
        if r1 and r1.get("ratio"):
            add("cells, Gear, 1 thread >= 1.5x LAMMPS serial at N=%d" % n, "%.2fx%s" % (
                r1["ratio"], " (per loop CPU-second: %.2fx)" % r1["ratio_cpu"] if r1.get("ratio_cpu") else ""),
                r1["ratio"] >= 1.5, "%+.0f %% of the target" % (100 * (r1["ratio"] / 1.5 - 1)))
        r2 = by.get((n, 2))
        if r1 and r2 and r1.get("grainflow_pps") and r2.get("grainflow_pps"):
            sp = float(r2["grainflow_pps"]) / float(r1["grainflow_pps"])
            add("2 threads TBB >= 1.8x the 1-thread rate at N=%d" % n, "%.2fx" % sp, sp >= 1.8, "%+.0f %% of the target" % (100 * (sp / 1.8 - 1)))
        if r2 and r2.get("ratio"):
            add("2 threads TBB >= 1.5x LAMMPS with 2 MPI ranks at N=%d" % n, "%.2fx" % r2["ratio"], r2["ratio"] >= 1.5,
                "%+.0f %% of the target" % (100 * (r2["ratio"] / 1.5 - 1)))
    for r in mem_rows:
        add("N=%d within 1 GiB RSS" % r["grains"], "%.1f MiB" % r["maxrss_mib"], r["within_1gib"],
            "%.0f %% of 1 GiB" % (100 * r["maxrss_mib"] / 1024.0))
    if "intruder" in losses:
        loss = losses["intruder"]
        add("Brazil nut (as shipped) loses <= 15 % of the rate of the bed without intruder", "%.1f %% loss" % (100 * loss),
            loss <= 0.15, "the bed without intruder stays a square column stack with half the contacts: see brazil.md")
    if "intruder-jittered" in losses:
        loss = losses["intruder-jittered"]
        add("Brazil nut from the jittered lattice loses <= 15 % of the rate of the same bed without intruder",
            "%.1f %% loss" % (100 * loss), loss <= 0.15, "")
    md.append("")
    md.append("Total time of `tools/bench.py all`: %.0f s." % (time.time() - t0))
    write_md(os.path.join(ctx.out, "targets.md"), md)
    print("targets (measured, not asserted):")
    for v in verdicts:
        print("  " + v)
    last = [r for r in peer_rows if r.get("ratio")]
    if last:
        r = last[0]
        print("ratio grainflow/LAMMPS = %.3f (N=%d, %d thread(s)/rank(s), cells, same session)" % (r["ratio"], r["grains"], r["threads"]))

