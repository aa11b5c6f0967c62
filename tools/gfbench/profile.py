"""The `profile` subcommand: seconds per stage of the step for each detector and bed size, serial
and on one thread (the paper's Tables 1-3), written to profile.csv and profile.md."""

import os

from .beds import START_OVERLAP, bench_config, describe_bed, make_bed
from .common import STAGES, fmt, header_lines, int_list, str_list, write_csv, write_md
from .grainflow_jobs import Job, measure

STAGE_NAMES = {"predict": "Predict states", "detect": "Detect contact", "forces": "Calculate forces",
               "correct": "Correct states", "neighbours": "List of neighbors"}  # the paper's


def cmd_profile(ctx, grains=None, steps=None, detectors=None):
    a = ctx.args
    grains = grains or int_list(a.grains)
    steps = steps or a.steps
    detectors = detectors or str_list(a.detectors)
    rows = []
    tables = []
    for n in grains:
        bed = make_bed(ctx, n)
        cfg = bench_config(ctx, bed, steps)
        jobs = []
        for d in detectors:
            if d == "all-pairs" and n > a.all_pairs_max:
                continue
            if d == "verlet-list" and n > a.verlet_list_max:
                continue
            jobs.append(Job("profile-n%d-%s" % (n, d), n, detector=d, steps=steps, config=cfg))
        measure(ctx, jobs)
        res = {}
        for j in jobs:
            s = j.summary()
            if not s:
                continue
            res[j.detector] = s
            row = {"grains": n, "detector": j.detector, "steps": steps, "backend": "serial", "threads": 1}
            for k in STAGES:
                row[k + "_s"] = round(s[k], 6)
            row.update({"stage_sum_s": round(s["stage_sum"], 6), "wall_s": round(s["wall"], 6),
                        "wall_min_s": round(s["wall_min"], 6), "wall_max_s": round(s["wall_max"], 6),
                        "spread": round(s["spread"], 4), "cpu_s": round(s["cpu"], 4), "process_wall_s": round(s["process_wall"], 4),
                        "setup_s": round(max(0.0, s["process_wall"] - s["wall"]), 4), "particle_steps_per_s": round(s["pps"]), "rebuilds": s["rebuilds"], "contacts": s["contacts"],
                        "repeats": s["repeats"], "dt": s["dt"], "collision_time": s["collision_time"],
                        "integrator": s["integrator"], "maxrss_mib": round(s["maxrss_kib"] / 1024.0, 1),
                        "load1": round(s["load1"], 2)})
            rows.append(row)
        tables.append((n, bed, res))
    fields = ["grains", "detector", "steps", "backend", "threads"] + [k + "_s" for k in STAGES] + [
        "stage_sum_s", "wall_s", "wall_min_s", "wall_max_s", "spread", "cpu_s", "process_wall_s", "setup_s", "particle_steps_per_s",
        "rebuilds", "contacts", "repeats", "dt", "collision_time", "integrator", "maxrss_mib", "load1"]
    write_csv(os.path.join(ctx.out, "profile.csv"), ctx.info, fields, rows)
    md = header_lines(ctx.info, "grainflow profile: seconds per stage (the paper's Tables 1-3)", [
        ("runs", "serial backend, 1 thread, %d steps, median of %d repeat(s) after %d warm-up run(s), pinned with taskset"
         % (steps, a.repeats, a.warmup)),
        ("step", ctx.info["step_note"]),
        ("bed", "%s; started at rest from the cached bed (`--set particles.file=...`, `particles.max_start_overlap = %g`)"
         % (describe_bed(ctx.eng), START_OVERLAP)),
        ("stages", "summary.json `stages`: predict (incl. wall motion), detect (for all-pairs incl. its O(N^2) search "
                   "every step), forces (incl. wall forces), correct, neighbours (displacement check and the Verlet-"
                   "list / cell rebuilds; the first build happens before the timed loop)"),
    ])
    start = len(md)
    for n, bed, res in tables:
        dets = [d for d in detectors if d in res]
        md.append("## %s grains, %d steps" % (format(n, ","), steps))
        md.append("")
        md.append("Bed: %s; width %.1f, height %.1f." % (bed["method"], bed["width"], bed["bed_height"]))
        md.append("")
        md.append("| Function | " + " | ".join(dets) + " |")
        md.append("|---|" + "---:|" * len(dets))
        for k in STAGES:
            md.append("| %s | " % STAGE_NAMES[k] + " | ".join(fmt(res[d][k]) for d in dets) + " |")
        md.append("| sum of stages | " + " | ".join(fmt(res[d]["stage_sum"]) for d in dets) + " |")
        md.append("| step loop wall (min..max) | " + " | ".join(
            "%s (%s..%s)" % (fmt(res[d]["wall"]), fmt(res[d]["wall_min"]), fmt(res[d]["wall_max"])) for d in dets) + " |")
        md.append("| set-up incl. reading the bed and the first neighbour build (process wall - loop) | " + " | ".join(
            fmt(max(0.0, res[d]["process_wall"] - res[d]["wall"])) for d in dets) + " |")
        md.append("| CPU s (whole process) | " + " | ".join(fmt(res[d]["cpu"]) for d in dets) + " |")
        md.append("| particle-steps/s | " + " | ".join(fmt(res[d]["pps"]) for d in dets) + " |")
        md.append("| neighbour builds (incl. the first) | " + " | ".join(str(res[d]["rebuilds"]) for d in dets) + " |")
        md.append("| contacts at the end | " + " | ".join(str(res[d]["contacts"]) for d in dets) + " |")
        md.append("")
        skipped = [d for d in detectors if d not in res]
        if skipped:
            md.append("Not run at this size: %s (limits --all-pairs-max %d, --verlet-list-max %d)." % (
                ", ".join(skipped), a.all_pairs_max, a.verlet_list_max))
            md.append("")
    write_md(os.path.join(ctx.out, "profile.md"), md)
    print("\n".join(md[start:]))
    return tables
