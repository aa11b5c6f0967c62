"""The `memory` subcommand: the maximum resident set size of a run on a big bed (/usr/bin/time -v,
else wait4's ru_maxrss) against the 1 GiB target; written to memory.csv and memory.md."""

import json
import os
import re
import shutil

from .beds import bench_config, make_bed
from .common import cpus_for, header_lines, int_list, run_timed, tail, write_csv, write_md
from .grainflow_jobs import Job


def cmd_memory(ctx, grains=None, steps=None):
    a = ctx.args
    grains = grains or int_list(a.grains)
    steps = steps or a.steps
    rows = []
    timev = "/usr/bin/time" if os.path.exists("/usr/bin/time") else None
    threads = min(int_list(a.threads)[-1] if a.threads else 1, len(cpus_for(1024)))
    for n in grains:
        bed = make_bed(ctx, n)
        cfg = bench_config(ctx, bed, steps)
        backend = "serial" if threads == 1 else "tbb"
        j = Job("memory-n%d" % n, n, detector="cells", backend=backend, threads=threads, steps=steps, config=cfg)
        out = ctx.run_dir(j.name)
        cmd = j.command(ctx, out, steps)
        if timev:
            cmd = [timev, "-v"] + cmd
        logp = os.path.join(out, "log.txt")
        rc, wall, cpu, rss = run_timed(cmd, threads, ctx.pin, logp, {"OMP_NUM_THREADS": str(threads)}, timeout=a.timeout)
        text = tail(logp, 40)
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
        kib = int(m.group(1)) if m else rss
        s = {}
        try:
            with open(os.path.join(out, "summary.json")) as f:
                s = json.load(f)
        except OSError:
            pass
        row = {"grains": n, "steps": steps, "backend": backend, "threads": threads, "detector": "cells",
               "maxrss_kib": kib, "maxrss_mib": round(kib / 1024.0, 1), "limit_mib": 1024,
               "within_1gib": kib <= 1048576, "source": "/usr/bin/time -v" if m else "wait4 ru_maxrss",
               "particle_steps_per_s": round(s.get("particle_steps_per_second", 0)), "exit": rc,
               "bytes_per_grain": round(kib * 1024.0 / n)}
        rows.append(row)
        print("memory N=%d: maximum resident set size %.1f MiB (%s), %d bytes per grain, %s 1 GiB" % (
            n, kib / 1024.0, row["source"], row["bytes_per_grain"], "within" if row["within_1gib"] else "ABOVE"))
        if not a.keep_runs:
            shutil.rmtree(out, ignore_errors=True)
    fields = ["grains", "steps", "backend", "threads", "detector", "maxrss_kib", "maxrss_mib", "limit_mib", "within_1gib",
              "bytes_per_grain", "source", "particle_steps_per_s", "exit"]
    write_csv(os.path.join(ctx.out, "memory.csv"), ctx.info, fields, rows)
    md = header_lines(ctx.info, "grainflow memory: maximum resident set size", [("step", ctx.info["step_note"])])
    md.append("| grains | steps | backend x threads | max RSS MiB | bytes/grain | within 1 GiB |")
    md.append("|---:|---:|---|---:|---:|---|")
    for r in rows:
        md.append("| %s | %d | %s x %d | %.1f | %d | %s |" % (format(r["grains"], ","), r["steps"], r["backend"], r["threads"],
                                                        r["maxrss_mib"], r["bytes_per_grain"], "yes" if r["within_1gib"] else "no"))
    md.append("")
    write_md(os.path.join(ctx.out, "memory.md"), md)
    return rows

