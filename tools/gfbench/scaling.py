"""The `scaling` subcommand: wall time, speedup and efficiency against bed size and threads for
every detector and backend variant (the paper's Figures 3-4), with the log-log slopes of time vs
N, and the shaken Brazil-nut sample (issue 12) as its own workload (unless --no-shaken); written to
scaling.csv and scaling.md, plotted by tools/bench_plot.py."""

import math
import os

from .beds import bench_config, make_bed
from .common import STAGES, fmt, header_lines, int_list, str_list, write_csv, write_md
from .grainflow_jobs import Job, measure
from .plot import plot
from .shaken import SAMPLE, TIMING_SETS, Twin


def loglog_slope(points):
    pts = [(math.log(n), math.log(t)) for n, t in points if n > 0 and t > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx > 0 else None


def job_rows(jobs, n, d, steps, workload="bed"):
    """One row per measured job, with the speedup over the same variant's 1-thread run."""
    rows, base = [], {}
    for j in jobs:
        s = j.summary()
        if not s:
            continue
        v = "serial" if j.backend == "serial" else "%s:%s" % (j.backend, j.variant)
        if j.threads == 1:
            base[v] = s["wall"]
        row = {"grains": n, "workload": workload, "detector": d, "variant": v, "backend": j.backend,
               "partitioner_or_schedule": j.variant or "", "threads": j.threads, "steps": steps,
               "wall_s": round(s["wall"], 6), "wall_min_s": round(s["wall_min"], 6), "wall_max_s": round(s["wall_max"], 6),
               "spread": round(s["spread"], 4), "cpu_s": round(s["cpu"], 4), "particle_steps_per_s": round(s["pps"]),
               "repeats": s["repeats"], "rebuilds": s["rebuilds"], "load1": round(s["load1"], 2)}
        for k in STAGES:
            row[k + "_s"] = round(s[k], 6)
        rows.append(row)
    for r in rows:
        b = base.get(r["variant"])
        r["speedup"] = round(b / r["wall_s"], 4) if b and r["wall_s"] > 0 else ""
        r["efficiency"] = round(b / r["wall_s"] / r["threads"], 4) if b and r["wall_s"] > 0 else ""
    return rows


def shaken_jobs(ctx, threads, variants, steps):
    """The shaken sample (samples/brazil_nut.toml, cells) from its settled bed, as tools/bench_shaken.py
    and `bench.py shaken` run it (gfbench/shaken.py's Twin settles it once): `steps` shaken steps,
    observers off (TIMING_SETS, one trace row at the end), serial and every variant x threads."""
    tw = Twin(ctx, os.path.join(ctx.work, "shaken-scaling"))
    extra = []
    for s in tw.sets + TIMING_SETS + ["simulation.trace_every=%d" % steps]:
        extra += ["--set", s]
    n = len(tw.bed)
    jobs = [Job("scaling-shaken-serial", n, detector="cells", steps=steps, config=SAMPLE, extra=extra)]
    for v in variants:
        backend, part = v.split(":")
        for t in threads:
            jobs.append(Job("scaling-shaken-%s-%s-t%d" % (backend, part, t), n, detector="cells", backend=backend,
                            threads=t, variant=part, steps=steps, config=SAMPLE, extra=extra))
    measure(ctx, jobs)
    hashes = {r.get("state_hash") for j in jobs for r in j.results}
    return tw, jobs, job_rows(jobs, n, "cells", steps, workload="shaken"), hashes


def shaken_note(shaken, a):
    tw, jobs, rows, hashes = shaken
    same = ("all %d runs end with one state_hash (the backends bit-identical)" % sum(len(j.results) for j in jobs)
            if len(hashes) == 1 else "the runs end with %d different state_hashes" % len(hashes))
    return ("samples/brazil_nut.toml (%d grains with the intruder, detector cells, velocity Verlet at the sample's dt = "
            "%.6g = t_c/%g) from its settled bed (%d settling steps with the box at rest, as tools/bench_shaken.py), "
            "%d shaken steps per run (`--set particles.file=... shaking.start_steps=0 output.vtk=false "
            "output.checkpoint_every=0 output.final_state=false %s simulation.trace_every=%d`), median of %d repeat(s) "
            "after %d warm-up run(s), interleaved; %s; the table \"shaken sample\" below" % (
                len(tw.bed), tw.dt, tw.settle_summary["collision_time"] / tw.dt, tw.settle_summary["steps"],
                a.shaken_steps, " ".join(TIMING_SETS), a.shaken_steps, a.repeats, a.warmup, same))


def shaken_table(shaken):
    tw, jobs, rows, hashes = shaken
    md = ["## shaken sample", "",
          "The shaken Brazil-nut sample (%d grains, cells) from its settled bed: wall time per shaken step of the step "
          "loop; the neighbour rebuilds of a run (its first build included). Its step is the sample's (velocity Verlet "
          "at t_c/10), not the beds' Gear step above." % len(tw.bed), "",
          "| variant | threads | steps | wall s per step (min..max) | speed-up | efficiency | rebuilds | particle-steps/s |",
          "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append("| %s | %d | %d | %s (%s..%s) | %s | %s | %d | %s |" % (
            r["variant"], r["threads"], r["steps"], fmt(r["wall_s"] / r["steps"]), fmt(r["wall_min_s"] / r["steps"]),
            fmt(r["wall_max_s"] / r["steps"]), fmt(r.get("speedup") or None), fmt(r.get("efficiency") or None),
            r["rebuilds"], fmt(float(r["particle_steps_per_s"]))))
    md.append("")
    return md


def cmd_scaling(ctx, grains=None, threads=None, steps=None):
    a = ctx.args
    grains = grains or int_list(a.grains)
    threads = threads or int_list(a.threads)
    base_steps = steps or a.steps
    detectors = str_list(a.detectors)
    variants = str_list(a.variants)
    rows = []
    for n in grains:
        bed = make_bed(ctx, n)
        for d in detectors:
            if (d == "all-pairs" and n > a.scaling_all_pairs_max) or (d == "verlet-list" and n > a.scaling_verlet_list_max):
                continue
            # Every run long enough to time (a few hundred ms at least): small beds get more
            # steps, up to --scaling-min-particle-steps particle-steps (all-pairs keeps `steps`,
            # its cost grows as N^2).
            steps = base_steps if d == "all-pairs" else max(base_steps, -(-int(a.scaling_min_particle_steps) // n))
            cfg = bench_config(ctx, bed, steps)
            jobs = [Job("scaling-n%d-%s-serial" % (n, d), n, detector=d, steps=steps, config=cfg)]
            for v in variants:
                backend, part = v.split(":")
                for t in threads:
                    jobs.append(Job("scaling-n%d-%s-%s-%s-t%d" % (n, d, backend, part, t), n, detector=d, backend=backend,
                                    threads=t, variant=part, steps=steps, config=cfg))
            measure(ctx, jobs)
            rows += job_rows(jobs, n, d, steps)
    shaken = [] if a.no_shaken else shaken_jobs(ctx, threads, variants, a.shaken_steps)
    shaken_rows = shaken[2] if shaken else []
    fields = ["grains", "workload", "detector", "variant", "backend", "partitioner_or_schedule", "threads", "steps", "wall_s",
              "wall_min_s", "wall_max_s", "spread", "speedup", "efficiency", "cpu_s", "particle_steps_per_s", "repeats",
              "rebuilds", "load1"] + [k + "_s" for k in STAGES]
    write_csv(os.path.join(ctx.out, "scaling.csv"), ctx.info, fields, rows + shaken_rows)
    # Slopes of time vs N per detector (1 thread, serial backend) and per variant at the most threads.
    slopes = []
    tmax = max(threads)
    for d in detectors:
        for v, t in [("serial", 1)] + [(v, tmax) for v in variants]:
            pts = [(r["grains"], r["wall_s"] / r["steps"]) for r in rows
                   if r["detector"] == d and r["variant"] == v and r["threads"] == t]
            s = loglog_slope(pts)
            if s is not None:
                slopes.append((d, v, t, s, [p[0] for p in pts]))
    md = header_lines(ctx.info, "grainflow scaling: wall time, speedup and efficiency (the paper's Figures 3-4)", [
        ("runs", "%d steps per run, more for small beds so that a run has at least %.3g particle-steps (not all-pairs; "
                 "the steps column has each), median of %d repeat(s) after %d warm-up run(s), threads %s, pinned with "
                 "taskset to the first `threads` CPUs; speedup = T(1 thread) / T(p threads) of the same backend and "
                 "partitioner/schedule, efficiency = speedup / p; slopes from the wall time per step" % (
                     base_steps, a.scaling_min_particle_steps, a.repeats, a.warmup, ",".join(map(str, threads)))),
        ("step", ctx.info["step_note"]),
        ("shaken sample", shaken_note(shaken, a) if shaken else "not measured (--no-shaken)"),
        ("plots", "fig3_walltime.png, fig4_speedup_efficiency_*.png, fig_variants.png (tools/bench_plot.py)"),
    ])
    md.append("## log-log slope of wall time vs N")
    md.append("")
    md.append("| detector | variant | threads | slope | grain counts |")
    md.append("|---|---|---:|---:|---|")
    for d, v, t, s, ns in slopes:
        md.append("| %s | %s | %d | %.2f | %s |" % (d, v, t, s, ",".join(map(str, ns))))
    md.append("")
    for n in grains:
        md.append("## %s grains" % format(n, ","))
        md.append("")
        md.append("| detector | variant | threads | steps | wall s (min..max) | speedup | efficiency | particle-steps/s |")
        md.append("|---|---|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            if r["grains"] == n:
                md.append("| %s | %s | %d | %d | %s (%s..%s) | %s | %s | %s |" % (
                    r["detector"], r["variant"], r["threads"], r["steps"], fmt(r["wall_s"]), fmt(r["wall_min_s"]), fmt(r["wall_max_s"]),
                    fmt(r.get("speedup") or None), fmt(r.get("efficiency") or None), fmt(float(r["particle_steps_per_s"]))))
        md.append("")
    if shaken:
        md += shaken_table(shaken)
    write_md(os.path.join(ctx.out, "scaling.md"), md)
    for d, v, t, s, ns in slopes:
        print("slope of log(wall time) vs log(N): detector %-11s %-15s threads %d: %.2f (N = %s)" % (d, v, t, s, ",".join(map(str, ns))))
    for r in shaken_rows:
        if r["threads"] > 1:
            print("shaken sample (%d grains, cells) %-15s threads %d: speedup %s" % (r["grains"], r["variant"], r["threads"],
                                                                                    fmt(r["speedup"] or None)))
    plot(ctx)
    return rows, slopes

