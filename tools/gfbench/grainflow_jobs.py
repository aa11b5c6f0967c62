"""One grainflow configuration measured (Job: its command line, a run read back from summary.json
and trace.csv, the median summary of its repeats) and measure(), which warms up and then runs the
repeats of several jobs interleaved."""

import csv
import json
import os
import shutil
import statistics

from .common import STAGES, log, run_timed, tail


def finish_run(job, ctx, r, out, keep):
    """Records a measured run (unless it was the warm-up) and removes its directory."""
    if keep:
        job.results.append(r)
    if not ctx.args.keep_runs:
        shutil.rmtree(out, ignore_errors=True)
    return r


class Job:
    def __init__(self, name, n, detector="cells", backend="serial", threads=1, variant=None, steps=1000, config=None,
                 extra=()):
        self.name, self.n, self.detector, self.backend, self.threads = name, n, detector, backend, threads
        self.variant, self.steps, self.config, self.extra = variant, steps, config, list(extra)
        self.results = []

    def command(self, ctx, out, steps):
        cmd = [ctx.grainflow, "run", self.config, "--out", out, "--quiet", "--steps", str(steps),
               "--detector", self.detector, "--backend", self.backend, "--threads", str(self.threads)]
        if self.variant and self.backend == "tbb":
            cmd += ["--partitioner", self.variant]
        if self.variant and self.backend == "openmp":
            cmd += ["--schedule", self.variant]
        if ctx.args.rebuild_every:
            cmd += ["--set", "neighbours.rebuild_every=%d" % ctx.args.rebuild_every]
        return cmd + self.extra

    def run(self, ctx, steps=None, keep=True, allow_zero=False):
        steps = steps if (allow_zero and steps == 0) else (steps or self.steps)
        out = ctx.run_dir(self.name)
        cmd = self.command(ctx, out, steps)
        env = {"OMP_NUM_THREADS": str(self.threads)}
        load1 = os.getloadavg()[0]
        rc, wall, cpu, rss = run_timed(cmd, self.threads, ctx.pin, os.path.join(out, "log.txt"), env,
                                       timeout=ctx.args.timeout)
        if rc != 0:
            log("bench: FAILED (exit %d): %s\n%s" % (rc, " ".join(cmd), tail(os.path.join(out, "log.txt"))))
            return None
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        r = {"wall": s["wall_seconds"], "process_wall": wall, "cpu": cpu, "maxrss_kib": rss,
             "pps": s["particle_steps_per_second"], "rebuilds": s["neighbour_rebuilds"], "contacts": s["contacts"],
             "dt": s["dt"], "collision_time": s["collision_time"], "kinetic": s["kinetic_energy"],
             "particles": s["particles"], "integrator": s["integrator"], "load1": load1,
             "state_hash": s.get("state_hash")}
        for k in STAGES:
            r[k] = s["stages"][k]
        try:
            with open(os.path.join(out, "trace.csv")) as f:
                # (the first line, "# grainflow run_id ...", is a comment)
                rows = list(csv.DictReader(l for l in f if not l.startswith("#")))
            tr = [float(row["contacts"]) for row in rows]
            r["mean_contacts"] = sum(tr[1:]) / len(tr[1:]) if len(tr) > 1 else (tr[0] if tr else 0.0)
            # (step, grain-grain contacts, kinetic energy with the rotational part) of every traced step
            r["trace"] = [(int(row["step"]), float(row["contacts"]), float(row["kinetic_energy"])) for row in rows]
        except (OSError, KeyError, ValueError):
            r["mean_contacts"] = 0.0
        return finish_run(self, ctx, r, out, keep)

    def summary(self):
        rs = self.results
        if not rs:
            return None
        med = lambda k: statistics.median(r[k] for r in rs)
        out = {k: med(k) for k in ("wall", "process_wall", "cpu", "pps", "maxrss_kib", "load1", "mean_contacts") + STAGES}
        out["wall_min"] = min(r["wall"] for r in rs)
        out["wall_max"] = max(r["wall"] for r in rs)
        out["spread"] = (out["wall_max"] - out["wall_min"]) / out["wall"] if out["wall"] > 0 else 0.0
        out["pps_min"] = min(r["pps"] for r in rs)
        out["pps_max"] = max(r["pps"] for r in rs)
        out["repeats"] = len(rs)
        last = rs[-1]
        for k in ("rebuilds", "contacts", "dt", "collision_time", "particles", "integrator", "kinetic"):
            out[k] = last[k]
        out["rebuilds_max"] = max(r["rebuilds"] for r in rs)
        out["stage_sum"] = sum(out[k] for k in STAGES)
        # Load-insensitive estimate: CPU seconds of the step loop (process CPU minus that of a
        # 0-step run: set-up, first neighbour build, teardown); a rate per busy core.
        setup = getattr(self, "setup_cpu", None)
        if setup is not None:
            loop_cpu = statistics.median(r["cpu"] - setup for r in rs)
            out["loop_cpu"] = loop_cpu
            out["pps_cpu"] = out["particles"] * self.steps / loop_cpu if loop_cpu > 0 else None
        return out

    def measure_setup(self, ctx):
        r = self.run(ctx, steps=0, keep=False, allow_zero=True)
        self.setup_cpu = r["cpu"] if r else None


class MpiJob(Job):
    """grainflow under `mpirun -np RANKS` (one domain per rank, the serial backend inside each),
    pinned like a multi-thread job to the first RANKS CPUs, one rank per core."""

    def __init__(self, name, n, ranks, **kw):
        super().__init__(name, n, threads=ranks, **kw)
        self.ranks = ranks

    def command(self, ctx, out, steps):
        cmd = super().command(ctx, out, steps)
        cmd[cmd.index("--backend") + 1] = "serial"
        cmd[cmd.index("--threads") + 1] = "1"
        return ["mpirun", "--allow-run-as-root", "-np", str(self.ranks), "--bind-to", "core"] + cmd


def has_mpi(grainflow):
    """Whether this grainflow binary has the MPI backend (links libmpi) and mpirun exists."""
    if not shutil.which("mpirun") or not shutil.which("ldd"):
        return False
    try:
        import subprocess
        out = subprocess.run(["ldd", grainflow], capture_output=True, text=True).stdout
    except OSError:
        return False
    return "libmpi" in out


def measure(ctx, jobs, repeats=None, warmup=None):
    """Warm-up runs, then `repeats` rounds over all jobs (interleaved)."""
    repeats = ctx.args.repeats if repeats is None else repeats
    warmup = ctx.args.warmup if warmup is None else warmup
    for j in jobs:
        j.max_repeats = repeats
        for _ in range(warmup):
            w = j.run(ctx, steps=min(j.steps, 100), keep=False)
            # A run predicted to take longer than --long-run seconds is measured once.
            if w and ctx.args.long_run and w["wall"] * j.steps / min(j.steps, 100) > ctx.args.long_run:
                j.max_repeats = 1
    for rep in range(repeats):
        for j in jobs:
            if rep >= j.max_repeats:
                continue
            r = j.run(ctx)
            if r:
                log("bench: %-40s repeat %d/%d: %.3f s, %.3g particle-steps/s" % (j.name, rep + 1, repeats, r["wall"], r["pps"]))
    return jobs
