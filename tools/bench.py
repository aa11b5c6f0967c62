#!/usr/bin/env python3
"""grainflow benchmarks (issue 6): the paper's profile tables (Tables 1-3), its scaling figures
(Figures 3-4), a peer comparison with LAMMPS, memory and the Brazil-nut overhead.

  tools/bench.py profile --grains 1000,10000,100000 --steps 1000 --out DIR
  tools/bench.py scaling --grains 100,1000,10000 --threads 1,2 --steps 200 --out DIR
  tools/bench.py peer --grains 10000 --steps 1000 --threads 1 --peer lammps --out DIR
  tools/bench.py memory --grains 1000000 --steps 100 --out DIR
  tools/bench.py brazil --steps 13000 --out DIR
  tools/bench.py all --out DIR            # everything above at sizes that finish here
  tools/bench.py bed --grains 100000      # only make (and cache) the settled bed

Every measurement: one short warm-up run per configuration, then --repeats timed runs
interleaved across the configurations being compared (so a change of machine load hits all of
them alike), the median and the min..max spread; each run pinned with taskset to the first
`threads` CPUs. grainflow's time is the step loop (summary.json `wall_seconds`, set-up and the
first neighbour build excluded), LAMMPS's is its "Loop time" (likewise).

The bed: a dense polydisperse (radii 1 +- 5 %) bed of disks settled under gravity in a box with
an open top, generated once with `grainflow run` (velocity Verlet, dt = t_c/10, settled until
the kinetic energy per grain is below 1e-3 m g r) and cached; large beds are made by tiling a
settled 100-row tile side by side, re-sorting the ids into the row-major order the generator
would give, and relaxing the seams. The benchmark runs use grainflow's defaults: the Gear
predictor-corrector at its default step dt = t_c/200 (`simulation.dt_fraction = 0.005`; Gear
gains energy at t_c/10 in a critically damped dense bed and the bed explodes).

Only the standard library is used here; the plots are drawn by tools/bench_plot.py, run with
/usr/bin/python3 (Debian's, which has matplotlib) when it is there.
"""

import argparse
import csv
import datetime
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.dirname(HERE)

# The bed's material and geometry (grainflow units: mean radius 1, g = 1, rho = 1/pi per area).
RHO = 1.0 / math.pi
RADIUS = 1.0
POLY = 0.05
KN, KT, ZETA, MU = 1000.0, 750.0, 1.0, 0.5
SKIN = 0.3
GAP = 0.05
SPACING = 2.0 * RADIUS * (1.0 + POLY) * (1.0 + GAP)  # the generator's lattice spacing
TILE_COLS, TILE_ROWS = 150, 100                      # beds above this are tiled
BED_VERSION = 2                                      # bump when the bed recipe changes
SETTLE_KE = 1e-3                                     # kinetic energy per grain, units m g r
DETECTORS = ("all-pairs", "verlet-list", "cells")
STAGES = ("predict", "detect", "forces", "correct", "neighbours")
VARIANTS = ("tbb:auto", "tbb:simple", "tbb:static", "tbb:affinity", "openmp:static", "openmp:dynamic", "openmp:guided")
STEP_NOTE = ("integrator: Gear predictor-corrector (grainflow's default) at its default step dt = t_c/200 "
             "(simulation.dt_fraction = 0.005); at t_c/10 Gear gains energy in this critically damped "
             "dense bed and the bed explodes.")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def die(msg):
    log("bench: " + msg)
    sys.exit(2)


def int_list(s):
    out = []
    for part in s.split(","):
        part = part.strip()
        if not part:
            continue
        if ".." in part:
            a, b = part.split("..")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(float(part)))
    return out


def str_list(s):
    return [p.strip() for p in s.split(",") if p.strip()]


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, int):
        return str(v)
    if v == 0:
        return "0"
    if abs(v) >= 1e5 or abs(v) < 1e-3:
        return "%.*e" % (digits - 1, v)
    return "%.*g" % (digits, v)


# --------------------------------------------------------------------------------------------
# Machine, build and load: the header of every table.

def find_grainflow(explicit):
    cands = [explicit] if explicit else []
    if os.environ.get("GRAINFLOW"):
        cands.append(os.environ["GRAINFLOW"])
    cands += ["/tmp/build-bench/grainflow", os.path.join(SRC, "build", "grainflow")]
    for c in cands:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return os.path.abspath(c)
    die("no grainflow binary (give --grainflow PATH or set GRAINFLOW); build it with\n"
        "  cmake -S . -B /tmp/build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release && ninja -C /tmp/build-bench grainflow")


def sh(cmd, default=""):
    try:
        return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return default


def machine_info(grainflow, peer=None):
    info = {}
    lscpu = sh(["lscpu"])
    kv = {}
    for line in lscpu.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            kv[k.strip()] = v.strip()
    info["cpu"] = kv.get("Model name", platform.processor() or "?")
    info["cpus"] = kv.get("CPU(s)", str(os.cpu_count()))
    info["cores_per_socket"] = kv.get("Core(s) per socket", "?")
    info["threads_per_core"] = kv.get("Thread(s) per core", "?")
    info["sockets"] = kv.get("Socket(s)", "?")
    try:
        info["allowed_cpus"] = len(os.sched_getaffinity(0))
    except AttributeError:
        info["allowed_cpus"] = os.cpu_count()
    mem = ""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal"):
                    mem = "%.1f GiB" % (int(line.split()[1]) / 1048576.0)
    except OSError:
        pass
    info["memory"] = mem
    info["kernel"] = platform.release()
    build = os.path.dirname(grainflow)
    cache = {}
    try:
        with open(os.path.join(build, "CMakeCache.txt")) as f:
            for line in f:
                m = re.match(r"^([A-Za-z_0-9]+):[A-Z]+=(.*)$", line.rstrip("\n"))
                if m:
                    cache[m.group(1)] = m.group(2)
    except OSError:
        pass
    cxx = cache.get("CMAKE_CXX_COMPILER", "c++")
    info["compiler"] = sh([cxx, "--version"]).splitlines()[0] if sh([cxx, "--version"]) else cxx
    flags = ""
    try:
        with open(os.path.join(build, "build.ninja")) as f:
            text = f.read()
        m = re.search(r"build CMakeFiles/grainflow_core\.dir/engine/simulation\.cpp\.o:.*?\n(?:  .*\n)*?  FLAGS = (.*)\n", text)
        if m:
            flags = m.group(1).strip()
    except OSError:
        pass
    if not flags:
        flags = (cache.get("CMAKE_CXX_FLAGS", "") + " " + cache.get("CMAKE_CXX_FLAGS_" + cache.get("CMAKE_BUILD_TYPE", "RELEASE").upper(), "")).strip()
    info["build_type"] = cache.get("CMAKE_BUILD_TYPE", "?")
    info["flags"] = flags
    try:
        import hashlib
        with open(grainflow, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()[:12]
        built = datetime.datetime.fromtimestamp(os.path.getmtime(grainflow), datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        info["binary"] = "%s (built %s, sha256 %s)" % (grainflow, built, digest)
    except OSError:
        info["binary"] = grainflow
    info["version"] = sh([grainflow, "--version"]).replace("grainflow", "").strip()
    commit = sh(["git", "-C", SRC, "rev-parse", "--short", "HEAD"])
    dirty = sh(["git", "-C", SRC, "status", "--porcelain", "--untracked-files=no"])
    info["commit"] = (commit + ("+dirty" if dirty else "")) if commit else "?"
    tbb = sh(["dpkg-query", "-W", "-f=${Version}", "libtbb12"])
    info["tbb"] = tbb or "?"
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    info["load_start"] = "%.2f %.2f %.2f" % os.getloadavg()
    info["uptime_start"] = sh(["uptime"])
    if peer:
        info["lammps"] = peer
    return info


def header_lines(info, title, extra=()):
    info["load_end"] = "%.2f %.2f %.2f" % os.getloadavg()
    out = ["# " + title, ""]
    rows = [
        ("machine", "%s, %s CPU(s) (%s socket(s) x %s core(s) x %s thread(s)), %s allowed, %s RAM, Linux %s" % (
            info["cpu"], info["cpus"], info["sockets"], info["cores_per_socket"], info["threads_per_core"],
            info["allowed_cpus"], info["memory"], info["kernel"])),
        ("compiler", info["compiler"]),
        ("flags", "%s (CMAKE_BUILD_TYPE=%s)" % (info["flags"], info["build_type"])),
        ("grainflow", "%s, source tree at commit %s when measured, binary %s; oneTBB %s" % (
            info["version"], info["commit"], info["binary"], info["tbb"])),
        ("date", info["date"]),
        ("load (1/5/15 min)", "%s at start, %s at end (`uptime`: %s)" % (info["load_start"], info["load_end"], info["uptime_start"])),
    ]
    if info.get("lammps"):
        rows.append(("LAMMPS", info["lammps"]))
    if info.get("rebuild_every"):
        rows.append(("neighbour rebuilds", "forced every %d steps (--rebuild-every), besides the skin/2 criterion"
                     % info["rebuild_every"]))
    rows += list(extra)
    for k, v in rows:
        out.append("- **%s**: %s" % (k, v))
    out.append("")
    return out


def csv_comment_header(info):
    info["load_end"] = "%.2f %.2f %.2f" % os.getloadavg()
    keys = ("cpu", "cpus", "allowed_cpus", "compiler", "flags", "version", "commit", "binary", "date", "load_start", "load_end")
    return ["# %s: %s" % (k, info.get(k, "")) for k in keys] + ["# " + STEP_NOTE]


def write_csv(path, info, fields, rows):
    with open(path, "w", newline="") as f:
        for line in csv_comment_header(info):
            f.write(line + "\n")
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fields})


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


# --------------------------------------------------------------------------------------------
# Running things.

def cpus_for(threads):
    try:
        allowed = sorted(os.sched_getaffinity(0))
    except AttributeError:
        allowed = list(range(os.cpu_count() or 1))
    if threads >= len(allowed):
        return allowed
    return allowed[:threads]


def run_timed(cmd, threads, pin, log_path, env=None, timeout=None):
    """Runs cmd pinned to the first `threads` CPUs; returns (exit code, wall s, cpu s, maxrss KiB)."""
    full = list(cmd)
    if pin and shutil.which("taskset"):
        full = ["taskset", "-c", ",".join(str(c) for c in cpus_for(threads))] + full
    e = dict(os.environ)
    e.update(env or {})
    t0 = time.perf_counter()
    with open(log_path, "w") as lf:
        p = subprocess.Popen(full, stdout=lf, stderr=subprocess.STDOUT, env=e)
        deadline = None if not timeout else t0 + timeout
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if deadline and time.perf_counter() > deadline:
                p.kill()
                pid, status, ru = os.wait4(p.pid, 0)
                break
            time.sleep(0.01)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status) if hasattr(os, "waitstatus_to_exitcode") else (status >> 8)
    return p.returncode, wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss


def tail(path, n=5):
    try:
        with open(path) as f:
            return "".join(f.readlines()[-n:])
    except OSError:
        return ""


class Context:
    def __init__(self, args):
        self.args = args
        self.grainflow = find_grainflow(args.grainflow)
        self.cache = os.path.abspath(args.cache or os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "grainflow-bench"))
        os.makedirs(self.cache, exist_ok=True)
        self.out = os.path.abspath(args.out) if getattr(args, "out", None) else None
        if self.out:
            os.makedirs(self.out, exist_ok=True)
            self.work = os.path.join(self.out, "runs")
        else:
            self.work = os.path.join(self.cache, "runs")
        os.makedirs(self.work, exist_ok=True)
        self.pin = not args.no_pin
        self.counter = 0
        self.info = None

    def run_dir(self, tag):
        self.counter += 1
        d = os.path.join(self.work, "%04d-%s" % (self.counter, re.sub(r"[^A-Za-z0-9_.-]+", "_", tag)))
        os.makedirs(d, exist_ok=True)
        return d


# --------------------------------------------------------------------------------------------
# The settled bed.

def bed_toml(width, height, count=None, file=None, steps=1000, integrator=None, dt_fraction=None, detector="cells",
             trace_every=None, checkpoint_every=0):
    lines = ["# generated by tools/bench.py", "[simulation]", "steps = %d" % steps, 'detector = "%s"' % detector,
             "trace_every = %d" % (trace_every or max(1, steps))]
    if integrator:
        lines.append('integrator = "%s"' % integrator)
    if dt_fraction:
        lines.append("dt_fraction = %r" % dt_fraction)
    lines += ["[particles]"]
    if file:
        lines += ['file = "%s"' % file, "max_start_overlap = 0.3"]
    else:
        lines += ["count = %d" % count, 'layout = "random"', "gap = %r" % GAP, "seed = 7"]
    lines += ["radius = %r" % RADIUS, "polydispersity = %r" % POLY, "density = %r" % RHO,
              "[material]", "kn = %r" % KN, "kt = %r" % KT, "damping = %r" % ZETA, "friction = %r" % MU,
              "[box]", "width = %r" % width, "height = %r" % height,
              "bottom = true", "left = true", "right = true", "top = false",
              "[gravity]", "vector = [0.0, -1.0]",
              "[neighbours]", "skin = %r" % SKIN,
              "[output]", "vtk = false", "checkpoint_every = %d" % checkpoint_every, ""]
    return "\n".join(lines)


def geometry(n):
    """Columns and rows of the generator's lattice for n grains (wide and low, as the paper's bed
    is not given: width ~ 1.5 sqrt(N) lattice sites, i.e. ~ sqrt(N) * 2.2 * 1.5 mean radii)."""
    cols = max(4, int(round(math.sqrt(n) * 1.5)))
    rows = int(math.ceil(n / cols))
    return cols, rows


def settle(ctx, dirname, toml_text, n, max_steps, segment, threads):
    """Runs (and resumes) the bed config until the kinetic energy per grain is below SETTLE_KE."""
    os.makedirs(dirname, exist_ok=True)
    cfg = os.path.join(dirname, "bed.toml")
    with open(cfg, "w") as f:
        f.write(toml_text)
    run = os.path.join(dirname, "run")
    backend = ["--backend", "tbb", "--threads", str(threads)] if threads > 1 else []
    cmd = [ctx.grainflow, "run", cfg, "--out", run, "--quiet", "--steps", str(segment)] + backend
    done = 0
    while True:
        rc, wall, _, _ = run_timed(cmd, threads, ctx.pin, os.path.join(dirname, "settle.log"))
        if rc != 0:
            die("settling the bed failed (%s):\n%s" % (" ".join(cmd), tail(os.path.join(dirname, "settle.log"))))
        done += segment
        with open(os.path.join(run, "summary.json")) as f:
            s = json.load(f)
        ke = s["kinetic_energy"] / n
        log("bench: bed %d grains: %d settling steps, kinetic energy per grain %.2e (%.0f s)" % (n, done, ke, wall))
        if ke < SETTLE_KE or done >= max_steps:
            return run, ke, done
        cmd = [ctx.grainflow, "resume", run, "--quiet", "--steps", str(segment)] + backend


def read_state(path):
    with open(path) as f:
        return [(float(r["x"]), float(r["y"]), float(r["radius"])) for r in csv.DictReader(f)]


def write_bed_csv(path, grains):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("x,y,radius\n")
        for x, y, r in grains:
            f.write("%.17g,%.17g,%.17g\n" % (x, y, r))
    os.replace(tmp, path)


def make_bed(ctx, n):
    """Path of the settled bed CSV (x,y,radius, at rest) of n grains and its box width."""
    key = "bed-v%d-n%d" % (BED_VERSION, n)
    d = os.path.join(ctx.cache, key)
    meta_path = os.path.join(d, "bed.json")
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            return json.load(f)
    os.makedirs(d, exist_ok=True)
    threads = min(2, len(cpus_for(64)))
    t0 = time.time()
    if n <= TILE_COLS * TILE_ROWS:
        cols, rows = geometry(n)
        width = cols * SPACING
        height = rows * SPACING * 2 + 20
        steps = 4000 + 40 * rows * rows  # the bed's bounce decays slowly: ~ rows^2
        run, ke, done = settle(ctx, os.path.join(d, "settle"), bed_toml(width, height, count=n, integrator="verlet",
                                                                          dt_fraction=0.1, trace_every=1000,
                                                                          checkpoint_every=4000),
                               n, max(steps, 16000) * 2, 4000, threads)
        grains = read_state(os.path.join(run, "final_state.csv"))
        method = "generated %d x %d lattice, settled %d Verlet steps at t_c/10" % (cols, rows, done)
    else:
        tile = os.path.join(ctx.cache, "tile-v%d-%dx%d" % (BED_VERSION, TILE_COLS, TILE_ROWS))
        tile_csv = os.path.join(tile, "tile.csv")
        if not os.path.exists(tile_csv):
            nt = TILE_COLS * TILE_ROWS
            run, ke, done = settle(ctx, tile, bed_toml(TILE_COLS * SPACING, TILE_ROWS * SPACING * 2 + 20, count=nt,
                                                       integrator="verlet", dt_fraction=0.1, trace_every=1000,
                                                       checkpoint_every=4000),
                                   nt, 120000, 4000, threads)
            write_bed_csv(tile_csv, read_state(os.path.join(run, "final_state.csv")))
            with open(os.path.join(tile, "tile.json"), "w") as f:
                json.dump({"settle_steps": done, "kinetic_per_grain": ke}, f)
        base = read_state(tile_csv)
        tw = TILE_COLS * SPACING + 0.3  # the seam: both tiles' edge grains overlap their wall a little
        tiles = int(math.ceil(n / len(base)))
        # Ids in the order the generator gives a full-width lattice: row-major over the whole
        # width (the tile's ids are row-major within the tile: id = row * TILE_COLS + col).
        allg = []
        for t in range(tiles):
            for i, (x, y, r) in enumerate(base):
                allg.append(((i // TILE_COLS, t, i % TILE_COLS), x + t * tw, y, r))
        # Cut to n grains with a vertical line (the new right wall), then row-major order.
        allg.sort(key=lambda g: g[1])
        allg = allg[:n]
        width = max(g[1] + g[3] for g in allg)
        allg.sort(key=lambda g: g[0])
        grains = [(x, y, r) for _, x, y, r in allg]
        raw = os.path.join(d, "tiled.csv")
        write_bed_csv(raw, grains)
        height = TILE_ROWS * SPACING * 2 + 20
        relax = 2000
        run, ke, done = settle(ctx, os.path.join(d, "relax"), bed_toml(width, height, file=raw, integrator="verlet",
                                                                       dt_fraction=0.1, trace_every=relax),
                               n, relax, relax, threads)
        grains = read_state(os.path.join(run, "final_state.csv"))
        method = ("%d tiles of a settled %d x %d bed side by side, cut to %d grains, ids row-major, seams relaxed %d "
                  "Verlet steps at t_c/10" % (tiles, TILE_COLS, TILE_ROWS, n, relax))
    path = os.path.join(d, "bed.csv")
    write_bed_csv(path, grains)
    ymax = max(y + r for _, y, r in grains)
    meta = {"grains": n, "csv": path, "width": width, "height": max(2 * ymax + 20, 50.0), "bed_height": ymax,
            "kinetic_per_grain_at_end": ke, "method": method, "seconds": round(time.time() - t0, 1)}
    with open(meta_path, "w") as f:
        json.dump(meta, f, indent=1)
    for sub in ("settle", "relax"):
        shutil.rmtree(os.path.join(d, sub), ignore_errors=True)  # keep the cache small
    return meta


def bench_config(ctx, bed, steps):
    """The benchmark config for a bed: Gear at its default step, no output in the loop."""
    d = os.path.join(ctx.cache, "configs")
    os.makedirs(d, exist_ok=True)
    path = os.path.join(d, "bench-n%d.toml" % bed["grains"])
    text = bed_toml(bed["width"], bed["height"], file=bed["csv"], steps=steps).replace(
        "[output]", "[output]\nfinal_state = false")
    with open(path, "w") as f:
        f.write(text)
    return path


# --------------------------------------------------------------------------------------------
def finish_run(job, ctx, r, out, keep):
    """Records a measured run (unless it was the warm-up) and removes its directory."""
    if keep:
        job.results.append(r)
    if not ctx.args.keep_runs:
        shutil.rmtree(out, ignore_errors=True)
    return r


# One grainflow configuration, measured.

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
             "particles": s["particles"], "integrator": s["integrator"], "load1": load1}
        for k in STAGES:
            r[k] = s["stages"][k]
        try:
            with open(os.path.join(out, "trace.csv")) as f:
                tr = [float(row["contacts"]) for row in csv.DictReader(f)]
            r["mean_contacts"] = sum(tr[1:]) / len(tr[1:]) if len(tr) > 1 else (tr[0] if tr else 0.0)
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


# --------------------------------------------------------------------------------------------
# profile: Tables 1-3.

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
        ("step", STEP_NOTE),
        ("bed", "settled dense polydisperse disks (radii 1 +- 5 %%), k_n = %g, k_t = %g, critical normal damping, "
                "mu = %g, skin %g, box walls left/right/bottom, g = 1; started at rest from the cached bed "
                "(`--set particles.file=...`, `particles.max_start_overlap = 0.3`)" % (KN, KT, MU, SKIN)),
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
        names = {"predict": "Predict states", "detect": "Detect contact", "forces": "Calculate forces",
                 "correct": "Correct states", "neighbours": "List of neighbors"}
        for k in STAGES:
            md.append("| %s | " % names[k] + " | ".join(fmt(res[d][k]) for d in dets) + " |")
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
    with open(os.path.join(ctx.out, "profile.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("\n".join(md[start:]))
    return tables


# --------------------------------------------------------------------------------------------
# scaling: Figures 3-4.

def loglog_slope(points):
    pts = [(math.log(n), math.log(t)) for n, t in points if n > 0 and t > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx > 0 else None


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
            base = {}
            for j in jobs:
                s = j.summary()
                if not s:
                    continue
                v = "serial" if j.backend == "serial" else "%s:%s" % (j.backend, j.variant)
                if j.threads == 1:
                    base[v] = s["wall"]
                row = {"grains": n, "detector": d, "variant": v, "backend": j.backend, "partitioner_or_schedule": j.variant or "",
                       "threads": j.threads, "steps": steps, "wall_s": round(s["wall"], 6), "wall_min_s": round(s["wall_min"], 6),
                       "wall_max_s": round(s["wall_max"], 6), "spread": round(s["spread"], 4), "cpu_s": round(s["cpu"], 4),
                       "particle_steps_per_s": round(s["pps"]), "repeats": s["repeats"], "rebuilds": s["rebuilds"],
                       "load1": round(s["load1"], 2)}
                for k in STAGES:
                    row[k + "_s"] = round(s[k], 6)
                rows.append(row)
            for r in rows:
                if r["grains"] == n and r["detector"] == d:
                    b = base.get(r["variant"])
                    r["speedup"] = round(b / r["wall_s"], 4) if b and r["wall_s"] > 0 else ""
                    r["efficiency"] = round(b / r["wall_s"] / r["threads"], 4) if b and r["wall_s"] > 0 else ""
    fields = ["grains", "detector", "variant", "backend", "partitioner_or_schedule", "threads", "steps", "wall_s",
              "wall_min_s", "wall_max_s", "spread", "speedup", "efficiency", "cpu_s", "particle_steps_per_s", "repeats",
              "rebuilds", "load1"] + [k + "_s" for k in STAGES]
    write_csv(os.path.join(ctx.out, "scaling.csv"), ctx.info, fields, rows)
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
        ("step", STEP_NOTE),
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
    with open(os.path.join(ctx.out, "scaling.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    for d, v, t, s, ns in slopes:
        print("slope of log(wall time) vs log(N): detector %-11s %-15s threads %d: %.2f (N = %s)" % (d, v, t, s, ",".join(map(str, ns))))
    plot(ctx)
    return rows, slopes


def plot(ctx):
    if ctx.args.no_plots:
        return
    py = "/usr/bin/python3"
    if not os.path.exists(py):
        log("bench: no /usr/bin/python3: plots skipped")
        return
    r = subprocess.run([py, os.path.join(HERE, "bench_plot.py"), ctx.out], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        lines = r.stdout.strip().splitlines()
        log("bench: plots not drawn: " + (lines[-1] if lines else "tools/bench_plot.py failed"))
    elif r.stdout.strip():
        log(r.stdout.strip())


# --------------------------------------------------------------------------------------------
# peer: LAMMPS.

MODEL_DIFFERENCES = [
    "integrator: grainflow Gear predictor-corrector (6 values) at dt = t_c/200; LAMMPS velocity Verlet "
    "(fix nve/sphere disc) at the same dt",
    "normal damping: grainflow gamma_n = 2 zeta sqrt(k_n m_eff) per pair (exactly critical for every pair); LAMMPS "
    "takes one gamma_n per unit effective mass, set to 2 zeta sqrt(k_n / m_eff) for two grains of the mean mass, so "
    "a pair's damping ratio is zeta sqrt(m_eff / m_eff,mean) (within about +-5 %% for radii 1 +- 5 %%)",
    "repulsion clamp: grainflow clamps the normal force at 0 for grain-grain and wall contacts; LAMMPS does so for "
    "grain-grain (pair_style keyword limit_damping) but its fix wall/gran (this version) lets a wall contact pull "
    "at the end of a collision",
    "Coulomb cap: grainflow mu * max(f_n, 0); LAMMPS mu * |f_n| (the same with the clamp)",
    "tangential history: both Cundall-Strack springs, F_t = -k_t s with k_t in force/distance (LAMMPS's Kt for "
    "gran/hooke/history is not a ratio to Kn and not 2/7 Kn unless NULL), projected onto the tangent plane each step "
    "without rescaling and rescaled on slip to carry the capped force; no tangential viscous damping in either "
    "(LAMMPS gamma_t = 0, dampflag 0). LAMMPS drops a pair's history when it leaves the neighbour list or loses contact; "
    "grainflow zeroes it on loss of contact and carries it across rebuilds by merging the lists",
    "neighbours: both bin/cell searches with skin %g rebuilt when a grain moved more than skin/2 (LAMMPS neighbor "
    "%g bin, neigh_modify delay 0 every 1 check yes); LAMMPS also re-sorts atoms spatially every 1000 steps (atom_modify "
    "sort default), grainflow never reorders" % (SKIN, SKIN),
    "parallelism: grainflow threads in one process (TBB or OpenMP); LAMMPS MPI ranks with spatial decomposition "
    "(this Debian LAMMPS has no OPENMP package)",
    "work per contact: grainflow's default force mode slots evaluates each contact once into a slot and gathers "
    "per particle (the paper's pair-twice evaluates it from both sides); LAMMPS newton off on one rank evaluates "
    "each pair once",
]


def lammps_info():
    lmp = shutil.which("lmp")
    if not lmp:
        return None, None
    out = sh([lmp, "-h"])
    m = re.search(r"LAMMPS - (.*?)\n", out + "\n")
    ver = m.group(1).strip() if m else "?"
    if "GRANULAR" not in out:
        die("this LAMMPS has no GRANULAR package (`lmp -h`)")
    mpi = shutil.which("mpirun")
    return lmp, "%s (%s), GRANULAR package, %s" % (ver, lmp, "OpenMPI mpirun" if mpi else "no mpirun")


def lammps_gamma_n(m_eff):
    """LAMMPS gran/hooke/history: F_n = k_n delta - m_eff gamma_n v_n, so gamma_n per unit mass."""
    return 2.0 * ZETA * math.sqrt(KN / m_eff)


def write_lammps_input(ctx, bed, steps, dt, ranks):
    d = os.path.join(ctx.cache, "lammps")
    os.makedirs(d, exist_ok=True)
    n = bed["grains"]
    data = os.path.join(d, "bed-n%d.data" % n)
    grains = read_state(bed["csv"])
    if not os.path.exists(data):
        tmp = data + ".tmp"
        ymax = max(y + r for _, y, r in grains)
        with open(tmp, "w") as f:
            f.write("LAMMPS data file: grainflow benchmark bed of %d disks (tools/bench.py)\n\n" % n)
            f.write("%d atoms\n1 atom types\n\n" % n)
            f.write("%r %r xlo xhi\n%r %r ylo yhi\n-0.5 0.5 zlo zhi\n\n" % (-2.0, bed["width"] + 2.0, -2.0, 2.0 * ymax + 50.0))
            # atom_style sphere: id type diameter density x y z; the density is overwritten by
            # `set ... density/disc` (mass = rho pi r^2 as in grainflow).
            f.write("Atoms # sphere\n\n")
            for i, (x, y, r) in enumerate(grains):
                f.write("%d 1 %.17g %.17g %.17g %.17g 0\n" % (i + 1, 2.0 * r, RHO, x, y))
        os.replace(tmp, data)
    r2 = sum(r * r for _, _, r in grains) / len(grains)
    m_mean = RHO * math.pi * r2
    g_pair = lammps_gamma_n(0.5 * m_mean)
    g_wall = lammps_gamma_n(m_mean)
    # tools/lammps/in.bed takes its variables from the command line (-var).
    variables = {"data": data, "rho": repr(RHO), "kn": repr(KN), "kt": repr(KT), "gn": repr(g_pair), "gnw": repr(g_wall),
                 "mu": repr(MU), "muw": repr(MU), "skin": repr(SKIN), "dt": repr(dt), "width": repr(bed["width"]),
                 "steps": str(steps)}
    return os.path.join(HERE, "lammps", "in.bed"), variables, {"gamma_n_pair": g_pair, "gamma_n_wall": g_wall, "m_mean": m_mean}


class LammpsJob:
    def __init__(self, n, ranks, steps, inp, variables):
        self.n, self.ranks, self.steps, self.inp, self.variables = n, ranks, steps, inp, variables
        self.name = "lammps-n%d-np%d" % (n, ranks)
        self.results = []

    def run(self, ctx, steps=None, keep=True):
        steps = steps or self.steps
        out = ctx.run_dir(self.name)
        lmp = shutil.which("lmp")
        cmd = [lmp, "-in", self.inp, "-log", "none", "-screen", "none"]
        v = dict(self.variables, steps=str(steps))
        for k, val in v.items():
            cmd += ["-var", k, val]
        if self.ranks > 1:
            mpi = ["mpirun", "--allow-run-as-root", "-np", str(self.ranks), "--bind-to", "core"]
            if self.ranks > len(cpus_for(1024)):
                mpi += ["--oversubscribe", "--bind-to", "none"]
            cmd = mpi + cmd
        cmd[cmd.index("-screen") + 1] = os.path.join(out, "screen.txt")
        env = {"OMP_NUM_THREADS": "1", "OMPI_MCA_btl_vader_single_copy_mechanism": "none"}
        rc, wall, cpu, rss = run_timed(cmd, self.ranks, ctx.pin and self.ranks == 1, os.path.join(out, "log.txt"), env,
                                       timeout=ctx.args.timeout)
        text = ""
        try:
            with open(os.path.join(out, "screen.txt")) as f:
                text = f.read()
        except OSError:
            pass
        m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
        if rc != 0 or not m:
            log("bench: LAMMPS FAILED (exit %d): %s\n%s%s" % (rc, " ".join(cmd), text[-1500:], tail(os.path.join(out, "log.txt"))))
            return None
        loop = float(m.group(1))
        atoms = int(m.group(4))
        r = {"wall": loop, "process_wall": wall, "cpu": cpu, "pps": atoms * steps / loop if loop > 0 else 0.0,
             "atoms": atoms}
        for sec in ("Pair", "Neigh", "Comm", "Modify", "Output", "Other"):
            mm = re.search(r"^%s\s*\|\s*([0-9.eE+-]+)?\s*\|\s*([0-9.eE+-]+)" % sec, text, re.M)
            r[sec.lower()] = float(mm.group(2)) if mm else 0.0
        mm = re.search(r"([0-9.]+)% CPU use with (\d+) MPI tasks", text)
        r["cpu_pct"] = float(mm.group(1)) if mm else 100.0
        r["loop_cpu"] = loop * r["cpu_pct"] / 100.0 * self.ranks  # CPU seconds of the loop, all ranks
        mm = re.search(r"Neighbor list builds = (\d+)", text)
        r["rebuilds"] = int(mm.group(1)) if mm else -1
        contacts = re.findall(r"^\s*%d\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)" % steps, text, re.M)
        r["contacts"] = float(contacts[-1][0]) / 2.0 if contacts else -1
        r["kinetic"] = float(contacts[-1][1]) if contacts else -1
        return finish_run(self, ctx, r, out, keep)

    def summary(self):
        rs = self.results
        if not rs:
            return None
        out = {k: statistics.median(r[k] for r in rs) for k in ("wall", "process_wall", "cpu", "pps", "pair", "neigh", "comm", "modify", "other", "loop_cpu", "cpu_pct")}
        out["pps_cpu"] = rs[-1]["atoms"] * self.steps / out["loop_cpu"] if out["loop_cpu"] > 0 else None
        out["pps_min"] = min(r["pps"] for r in rs)
        out["pps_max"] = max(r["pps"] for r in rs)
        out["repeats"] = len(rs)
        out["rebuilds"] = rs[-1]["rebuilds"]
        out["contacts"] = rs[-1]["contacts"]
        out["kinetic"] = rs[-1]["kinetic"]
        return out


def cmd_peer(ctx, grains=None, threads=None, steps=None, peer=None):
    a = ctx.args
    grains = grains or int_list(a.grains)
    threads = threads or int_list(a.threads)
    steps = steps or a.steps
    peer = peer or a.peer
    if peer == "lammps":
        lmp, lver = lammps_info()
        if not lmp:
            die("no `lmp` (apt-get install -y lammps), or use --peer none")
        ctx.info["lammps"] = lver
    rows = []
    lines = []
    for n in grains:
        bed = make_bed(ctx, n)
        cfg = bench_config(ctx, bed, steps)
        for t in threads:
            backend = "serial" if t == 1 else a.peer_backend
            gf = Job("peer-n%d-%s-t%d" % (n, backend, t), n, detector="cells", backend=backend, threads=t,
                     variant=(a.peer_partitioner if backend == "tbb" else None), steps=steps, config=cfg)
            jobs = [gf]
            conv = None
            if peer == "lammps":
                # dt from grainflow itself (its default Gear step for this bed).
                probe = gf.run(ctx, steps=1, keep=False)
                if not probe:
                    die("grainflow failed on the peer bed")
                inp, variables, conv = write_lammps_input(ctx, bed, steps, probe["dt"], t)
                jobs.append(LammpsJob(n, t, steps, inp, variables))
            gf.measure_setup(ctx)
            measure(ctx, jobs)
            g = gf.summary()
            lm = jobs[1].summary() if len(jobs) > 1 else None
            ratio = g["pps"] / lm["pps"] if (g and lm and lm["pps"] > 0) else None
            row = {"grains": n, "threads": t, "steps": steps, "grainflow_backend": backend,
                   "grainflow_detector": "cells", "grainflow_integrator": g["integrator"] if g else "",
                   "dt": g["dt"] if g else "", "grainflow_wall_s": round(g["wall"], 5) if g else "",
                   "grainflow_pps": round(g["pps"]) if g else "", "grainflow_pps_min": round(g["pps_min"]) if g else "",
                   "grainflow_pps_max": round(g["pps_max"]) if g else "", "grainflow_rebuilds": g["rebuilds"] if g else "",
                   "grainflow_contacts": g["contacts"] if g else "", "peer": peer, "repeats": g["repeats"] if g else 0,
                   "grainflow_loop_cpu_s": round(g["loop_cpu"], 5) if g and g.get("loop_cpu") else "",
                   "grainflow_pps_cpu": round(g["pps_cpu"]) if g and g.get("pps_cpu") else "",
                   "load1": round(g["load1"], 2) if g else ""}
            if lm:
                row.update({"lammps_ranks": t, "lammps_wall_s": round(lm["wall"], 5), "lammps_pps": round(lm["pps"]),
                            "lammps_pps_min": round(lm["pps_min"]), "lammps_pps_max": round(lm["pps_max"]),
                            "lammps_pair_s": round(lm["pair"], 4), "lammps_neigh_s": round(lm["neigh"], 4),
                            "lammps_comm_s": round(lm["comm"], 4), "lammps_modify_s": round(lm["modify"], 4),
                            "lammps_rebuilds": lm["rebuilds"], "lammps_contacts": lm["contacts"],
                            "lammps_gamma_n": round(conv["gamma_n_pair"], 6), "lammps_gamma_n_wall": round(conv["gamma_n_wall"], 6),
                            "ratio": round(ratio, 4) if ratio else "",
                            "lammps_loop_cpu_s": round(lm["loop_cpu"], 5), "lammps_cpu_pct": lm["cpu_pct"],
                            "lammps_pps_cpu": round(lm["pps_cpu"]) if lm.get("pps_cpu") else ""})
                if g and g.get("pps_cpu") and lm.get("pps_cpu"):
                    row["ratio_cpu"] = round(g["pps_cpu"] / lm["pps_cpu"], 4)
            rows.append(row)
            line = "peer N=%d, %d thread(s)/rank(s), %d steps: grainflow (%s, cells, gear) %s particle-steps/s [%s..%s]" % (
                n, t, steps, backend, fmt(g["pps"]) if g else "-", fmt(g["pps_min"]) if g else "-", fmt(g["pps_max"]) if g else "-")
            if lm:
                line += "; LAMMPS (%d rank(s)) %s [%s..%s]; ratio grainflow/LAMMPS = %.3f" % (
                    t, fmt(lm["pps"]), fmt(lm["pps_min"]), fmt(lm["pps_max"]), ratio)
                if row.get("ratio_cpu"):
                    line += " (per CPU-second of the loop: %.3f)" % row["ratio_cpu"]
            lines.append((line, ratio, n, t, row.get("ratio_cpu")))
    fields = ["grains", "threads", "steps", "grainflow_backend", "grainflow_detector", "grainflow_integrator", "dt",
              "grainflow_wall_s", "grainflow_pps", "grainflow_pps_min", "grainflow_pps_max", "grainflow_rebuilds",
              "grainflow_contacts", "peer", "lammps_ranks", "lammps_wall_s", "lammps_pps", "lammps_pps_min", "lammps_pps_max",
              "lammps_pair_s", "lammps_neigh_s", "lammps_comm_s", "lammps_modify_s", "lammps_rebuilds", "lammps_contacts",
              "lammps_gamma_n", "lammps_gamma_n_wall", "ratio", "grainflow_loop_cpu_s", "grainflow_pps_cpu",
              "lammps_loop_cpu_s", "lammps_cpu_pct", "lammps_pps_cpu", "ratio_cpu", "repeats", "load1"]
    write_csv(os.path.join(ctx.out, "peer.csv"), ctx.info, fields, rows)
    md = header_lines(ctx.info, "grainflow vs %s: particle-steps per second" % ("LAMMPS" if peer == "lammps" else "(no peer)"), [
        ("runs", "the same cached bed, same steps and dt, %d repeat(s) interleaved grainflow/LAMMPS after %d warm-up run(s); "
                 "grainflow: cells detector, serial backend at 1 thread, --backend %s (partitioner %s) above; LAMMPS: "
                 "MPI ranks = threads (`mpirun --allow-run-as-root -np N --bind-to core`)"
         % (a.repeats, a.warmup, a.peer_backend, a.peer_partitioner)),
        ("step", STEP_NOTE),
        ("LAMMPS input", "tools/lammps/in.bed: dimension 2, atom_style sphere, set density/disc (m = rho pi r^2), "
                         "pair_style gran/hooke/history Kn=%g Kt=%g gamma_n gamma_t=0 xmu=%g dampflag 0 limit_damping, "
                         "fix wall/gran hooke/history (xplane 0 W, yplane 0 NULL), fix nve/sphere disc (I = m r^2/2), "
                         "fix gravity, fix enforce2d, neighbor %g bin, neigh_modify delay 0 every 1 check yes, "
                         "comm_modify vel yes, newton off" % (KN, KT, MU, SKIN)),
        ("damping conversion", "grainflow: F_n = k_n delta + 2 zeta sqrt(k_n m_eff) d(delta)/dt; LAMMPS: F_n = k_n delta - "
                               "m_eff gamma_n v_n, so gamma_n = 2 zeta sqrt(k_n / m_eff): zeta = %g, m_eff = m_mean/2 for "
                               "grain pairs (gamma_n = %s), m_eff = m_mean for walls (gamma_n = %s)" % (
                                   ZETA, fmt(lammps_gamma_n(0.5 * RHO * math.pi * (1 + POLY ** 2 / 3)), 5),
                                   fmt(lammps_gamma_n(RHO * math.pi * (1 + POLY ** 2 / 3)), 5))),
    ])
    md.append("| grains | threads/ranks | grainflow particle-steps/s (min..max) | LAMMPS particle-steps/s (min..max) | ratio grainflow/LAMMPS | ratio per loop CPU-second | neighbour builds gf (incl. the first)/LAMMPS | contacts gf/LAMMPS | LAMMPS Pair/Neigh/Comm/Modify s |")
    md.append("|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        md.append("| %s | %d | %s (%s..%s) | %s | %s | %s | %s | %s | %s |" % (
            format(r["grains"], ","), r["threads"], fmt(float(r["grainflow_pps"] or 0)), fmt(float(r["grainflow_pps_min"] or 0)),
            fmt(float(r["grainflow_pps_max"] or 0)),
            ("%s (%s..%s)" % (fmt(float(r["lammps_pps"])), fmt(float(r["lammps_pps_min"])), fmt(float(r["lammps_pps_max"])))) if r.get("lammps_pps") else "-",
            ("%.3f" % r["ratio"]) if r.get("ratio") else "-",
            ("%.3f" % r["ratio_cpu"]) if r.get("ratio_cpu") else "-",
            "%s/%s" % (r["grainflow_rebuilds"], r.get("lammps_rebuilds", "-")),
            "%s/%s" % (r["grainflow_contacts"], ("%d" % r["lammps_contacts"]) if r.get("lammps_contacts") is not None else "-"),
            ("%s/%s/%s/%s" % (fmt(r["lammps_pair_s"]), fmt(r["lammps_neigh_s"]), fmt(r["lammps_comm_s"]), fmt(r["lammps_modify_s"]))) if r.get("lammps_pps") else "-"))
    md.append("")
    md.append("Rates are particle-steps per second of wall time of the step loop (the primary measure). 'Per loop "
              "CPU-second' divides by the CPU time the loop used instead (grainflow: process CPU minus that of a 0-step "
              "run; LAMMPS: Loop time x its '%CPU use'), which is less sensitive to other jobs on the machine; with "
              "2 threads/ranks it compares work per busy core, not speed.")
    md.append("")
    md.append("Remaining model differences (they change the trajectories, not the work per step much):")
    md.append("")
    for d in MODEL_DIFFERENCES:
        md.append("- " + d.replace("%%", "%"))
    md.append("")
    with open(os.path.join(ctx.out, "peer.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("model differences grainflow vs LAMMPS:")
    for d in MODEL_DIFFERENCES:
        print("  - " + d.replace("%%", "%"))
    print(STEP_NOTE)
    for line in lines:
        print(line[0])
    if peer == "lammps":
        last = [l for l in lines if l[1] is not None]
        if last:
            line, ratio, n, t, rcpu = last[-1]
            print("ratio grainflow/LAMMPS = %.3f (N=%d, %d thread(s)/rank(s), median particle-steps/s of %d repeat(s), same session%s)" % (
                ratio, n, t, a.repeats, "; per CPU-second of the loop %.3f" % rcpu if rcpu else ""))
        else:
            print("ratio grainflow/LAMMPS = n/a (a run failed)")
    else:
        print("ratio grainflow/peer: n/a (--peer none)")
    return rows


# --------------------------------------------------------------------------------------------
# memory: maximum resident set size of a big run.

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
    md = header_lines(ctx.info, "grainflow memory: maximum resident set size", [("step", STEP_NOTE)])
    md.append("| grains | steps | backend x threads | max RSS MiB | bytes/grain | within 1 GiB |")
    md.append("|---:|---:|---|---:|---:|---|")
    for r in rows:
        md.append("| %s | %d | %s x %d | %.1f | %d | %s |" % (format(r["grains"], ","), r["steps"], r["backend"], r["threads"],
                                                        r["maxrss_mib"], r["bytes_per_grain"], "yes" if r["within_1gib"] else "no"))
    md.append("")
    with open(os.path.join(ctx.out, "memory.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    return rows


# --------------------------------------------------------------------------------------------
# brazil: the Brazil-nut sample with and without its intruder.

def cmd_brazil(ctx, steps=None):
    """The sample as shipped vs the same with intruder_factor = 0, and both again from the jittered
    lattice (particles.layout = "random"). As shipped the grains start on an exact square lattice:
    without the intruder the columns stay stacked (about 1 contact per grain), with it the bed
    collapses around the intruder into a dense packing (about 2 per grain), so the literal pair
    compares different packings; the jittered pair settles both into the same kind of packing."""
    a = ctx.args
    steps = steps or a.brazil_steps
    sample = os.path.join(SRC, "samples", "brazil_nut.toml")
    common = ["--set", "output.checkpoint_every=0", "--set", "output.final_state=false"]
    no = ["--set", "particles.intruder_factor=0.0"]
    jit = ["--set", 'particles.layout="random"']
    cases = (("intruder", []), ("no-intruder", no), ("intruder-jittered", jit), ("no-intruder-jittered", jit + no))
    jobs = [Job("brazil-" + label, 2500, detector="cells", steps=steps, config=sample, extra=common + extra)
            for label, extra in cases]
    measure(ctx, jobs)
    sums = {label: j.summary() for (label, _), j in zip(cases, jobs)}
    losses = {}
    for a_, b_ in (("intruder", "no-intruder"), ("intruder-jittered", "no-intruder-jittered")):
        if sums[a_] and sums[b_]:
            losses[a_] = 1.0 - sums[a_]["pps"] / sums[b_]["pps"]
    rows = []
    for label, _ in cases:
        s = sums[label]
        if s:
            rows.append({"case": label, "layout": "random (jittered)" if "jittered" in label else "lattice (as shipped)",
                         "particles": s["particles"], "steps": steps, "integrator": s["integrator"],
                         "wall_s": round(s["wall"], 5), "wall_min_s": round(s["wall_min"], 5), "wall_max_s": round(s["wall_max"], 5),
                         "particle_steps_per_s": round(s["pps"]), "steps_per_s": round(steps / s["wall"], 2),
                         "mean_contacts": round(s.get("mean_contacts", 0)), "rebuilds": s["rebuilds"], "repeats": s["repeats"],
                         "rate_loss": round(losses[label], 4) if label in losses else ""})
    fields = ["case", "layout", "particles", "steps", "integrator", "wall_s", "wall_min_s", "wall_max_s", "particle_steps_per_s",
              "steps_per_s", "mean_contacts", "rebuilds", "repeats", "rate_loss"]
    write_csv(os.path.join(ctx.out, "brazil.csv"), ctx.info, fields, rows)
    md = header_lines(ctx.info, "Brazil-nut sample: rate with and without the intruder", [
        ("runs", "samples/brazil_nut.toml (velocity Verlet at t_c/10, cells, serial; 8000 settling steps then shaking), "
                 "%d steps, checkpoints off, median of %d; 'no-intruder' = the same with particles.intruder_factor = 0; "
                 "'jittered' = both with particles.layout = \"random\"" % (steps, a.repeats))])
    md.append("| case | layout | particles | wall s (min..max) | particle-steps/s | mean contacts (trace) | neighbour builds | rate loss vs no intruder |")
    md.append("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        md.append("| %s | %s | %d | %s (%s..%s) | %s | %d | %d | %s |" % (
            r["case"], r["layout"], r["particles"], fmt(r["wall_s"]), fmt(r["wall_min_s"]), fmt(r["wall_max_s"]),
            fmt(float(r["particle_steps_per_s"])), r["mean_contacts"], r["rebuilds"],
            ("%.1f %%" % (100 * r["rate_loss"])) if r["rate_loss"] != "" else ""))
    md.append("")
    md.append("As shipped the grains start on an exact square lattice: without the intruder the columns stay stacked "
              "(about one contact per grain), with it the bed collapses around the intruder into a dense packing (about "
              "two per grain, twice the force work), so the literal pair compares two different packings. From the "
              "jittered lattice both settle into the same kind of packing, and the difference is the intruder's cost.")
    md.append("")
    with open(os.path.join(ctx.out, "brazil.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    for k, v in losses.items():
        print("brazil nut (%s): %s particle-steps/s with the intruder, %s without: rate loss %.1f %%" % (
            "lattice as shipped" if k == "intruder" else "jittered lattice", fmt(sums[k]["pps"]),
            fmt(sums["no-" + k]["pps"]), 100 * v))
    return losses, rows


# --------------------------------------------------------------------------------------------
# all

def cmd_all(ctx):
    a = ctx.args
    t0 = time.time()
    prof_grains = int_list(a.grains) if a.grains else ([1000, 10000, 100000] + ([1000000] if a.large else []))
    scal_grains = int_list(a.scaling_grains) if a.scaling_grains else ([100, 1000, 10000, 100000] + ([1000000] if a.large else []))
    peer_grains = int_list(a.peer_grains) if a.peer_grains else [10000, 100000]
    mem_grains = int_list(a.memory_grains) if a.memory_grains else [1000000]
    nthreads = int_list(a.threads) if a.threads else list(range(1, len(cpus_for(1024)) + 1))
    a.threads = ",".join(map(str, nthreads))
    steps = a.steps or 1000
    scal_steps = a.scaling_steps or (a.steps or 200)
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
        ("step", STEP_NOTE), ("from", "; ".join(sources))])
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
    with open(os.path.join(ctx.out, "targets.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("targets (measured, not asserted):")
    for v in verdicts:
        print("  " + v)
    last = [r for r in peer_rows if r.get("ratio")]
    if last:
        r = last[0]
        print("ratio grainflow/LAMMPS = %.3f (N=%d, %d thread(s)/rank(s), cells, same session)" % (r["ratio"], r["grains"], r["threads"]))


def cmd_bed(ctx):
    for n in int_list(ctx.args.grains):
        meta = make_bed(ctx, n)
        print("%s  (%d grains, width %.1f, bed height %.1f, %s)" % (meta["csv"], n, meta["width"], meta["bed_height"], meta["method"]))


def main(argv=None):
    p = argparse.ArgumentParser(prog="bench.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("command", choices=["profile", "scaling", "peer", "memory", "brazil", "all", "bed"])
    p.add_argument("--out", help="output directory (CSV, Markdown, PNG)")
    p.add_argument("--grains", help="comma list of grain counts (all: the profile's)")
    p.add_argument("--steps", type=int, help="steps per timed run (profile/peer 1000, scaling 200, memory 100)")
    p.add_argument("--threads", help="comma list or range 1..N of thread counts (default 1..nproc; peer: 1)")
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--variants", default=",".join(VARIANTS), help="backend:partitioner|schedule list for scaling")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=1, help="warm-up runs (of at most 100 steps) per configuration")
    p.add_argument("--peer", choices=["lammps", "none"], default="lammps")
    p.add_argument("--peer-backend", default="tbb", choices=["tbb", "openmp"])
    p.add_argument("--peer-partitioner", default="auto")
    p.add_argument("--all-pairs-max", type=int, default=10000, help="profile: largest N for all-pairs")
    p.add_argument("--verlet-list-max", type=int, default=100000, help="profile: largest N for verlet-list (O(N^2) build)")
    p.add_argument("--scaling-all-pairs-max", type=int, default=1000)
    p.add_argument("--scaling-verlet-list-max", type=int, default=10000)
    p.add_argument("--rebuild-every", type=int, default=0, help="force a neighbour rebuild every K steps (0: on skin/2)")
    p.add_argument("--scaling-grains", help="all: grain counts of the scaling part (default 100..100000)")
    p.add_argument("--scaling-steps", type=int, help="all: steps of the scaling runs (default 200)")
    p.add_argument("--scaling-min-particle-steps", type=float, default=2e7,
                   help="scaling: at least this many particle-steps per run (more steps for small N; not for all-pairs)")
    p.add_argument("--peer-grains", help="all: grain counts of the peer part (default 10000,100000)")
    p.add_argument("--memory-grains", help="all: grain counts of the memory part (default 1000000)")
    p.add_argument("--memory-steps", type=int, default=100)
    p.add_argument("--brazil-steps", type=int, default=13000, help="brazil: steps (8000 settling + 2 shaking cycles)")
    p.add_argument("--reuse", action="store_true", help="all: keep the parts whose CSV is already in OUT")
    p.add_argument("--large", action="store_true", help="all: add 10^6 grains to the profile and scaling parts")
    p.add_argument("--grainflow", help="grainflow binary (default $GRAINFLOW, /tmp/build-bench/grainflow, build/grainflow)")
    p.add_argument("--cache", help="bed cache directory (default ~/.cache/grainflow-bench)")
    p.add_argument("--no-pin", action="store_true", help="do not pin with taskset")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--keep-runs", action="store_true", help="keep every run directory under OUT/runs")
    p.add_argument("--long-run", type=float, default=120.0,
                   help="a configuration whose warm-up predicts a run longer than this (s) is measured once (0: never)")
    p.add_argument("--timeout", type=float, default=None, help="seconds before a run is killed")
    a = p.parse_args(argv)
    if a.command != "bed" and not a.out:
        die("--out DIR is required")
    ctx = Context(a)
    ctx.info = machine_info(ctx.grainflow)
    ctx.info["rebuild_every"] = a.rebuild_every
    if a.command == "profile":
        a.grains = a.grains or "1000,10000,100000"
        a.steps = a.steps or 1000
        cmd_profile(ctx)
    elif a.command == "scaling":
        a.grains = a.grains or "100,1000,10000"
        a.threads = a.threads or "1..%d" % len(cpus_for(1024))
        a.steps = a.steps or 200
        cmd_scaling(ctx)
    elif a.command == "peer":
        a.grains = a.grains or "10000"
        a.threads = a.threads or "1"
        a.steps = a.steps or 1000
        cmd_peer(ctx)
    elif a.command == "memory":
        a.grains = a.grains or "1000000"
        a.steps = a.steps or a.memory_steps
        cmd_memory(ctx)
    elif a.command == "brazil":
        a.brazil_steps = a.steps or a.brazil_steps
        cmd_brazil(ctx)
    elif a.command == "bed":
        a.grains = a.grains or "10000"
        cmd_bed(ctx)
    else:
        cmd_all(ctx)
    if not a.keep_runs and ctx.out:
        shutil.rmtree(ctx.work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
