#!/usr/bin/env python3
"""grainflow vs LAMMPS on a settled 3D bed of spheres (issue 17): the LAMMPS twin validated, then
particle-steps per second at 1 thread vs 1 rank and 2 TBB threads vs 2 MPI ranks, interleaved.

    tools/bench_3d.py [--grains 10000,100000] [--threads 1,2] [--steps 1000] [--repeats 3] \\
        [--out out/bench_3d] [--grainflow build/grainflow] [--no-validate]
    tools/bench_3d.py --memory 1000000 [--threads 1,2] [--steps 20] [--out out/bench_3d]

The bed: N spheres (radius 1 +- 5 %, mass 1 for r = 1) generated on grainflow's jittered lattice
(particles.layout = "random") in a square box of side 20 diameters for 10^4 spheres (scaled by
sqrt(N / 10^4): the bed keeps its height), walls bottom/left/right/back/front, open top, poured
under gravity with grainflow's Verlet integrator (resumed in segments) until the kinetic energy per
sphere is below SETTLE_KE. Its final state is cached in ~/.cache/grainflow-bench/3d/ and both codes
start every timed run from it (positions, velocities and spins; same dt: grainflow's t_c/10).

The LAMMPS twin is tools/lammps/in.bed3d (pair gran/hooke/history, fix wall/gran, fix nve/sphere);
this script writes its data file and -var variables. Validation (unless --no-validate):
  (a) the settled bed of the first --grains value, VALIDATE_STEPS steps at 1 thread / 1 rank: the
      contacts, wall contacts, normal elastic energy and mean overlap of both final states, all
      computed here from the positions the same way, and the kinetic energy;
  (b) a pour: the unsettled lattice of POUR_GRAINS spheres (grainflow's start, written as a
      particle file and a LAMMPS data file) run POUR_STEPS steps: kinetic energy and contacts
      every POUR_EVERY steps from both codes' own traces, and the final states compared as in (a).

Timing: both codes' wall time of the step loop (grainflow summary.json wall_seconds; LAMMPS
"Loop time"), medians over --repeats rounds, each round running every (N, code, threads) once in
the order gf 1T, LAMMPS 1R, gf 2T, LAMMPS 2R after one short warm-up run each. grainflow runs the
serial backend at 1 thread and --backend tbb above; LAMMPS runs lmp directly at 1 rank and
`mpirun --bind-to core -np N` above. Peak RSS: /usr/bin/time -f %M around each process (each
MPI rank), summed over the ranks.

Writes DIR/results.json and DIR/report.md (the tables). Standard library and numpy.

--memory N: the peak RSS of both codes on N spheres (a multiple of 10^5): the settled 10^5 bed
tiled kx x kz times side by side in x and z (the box kx times as wide, kz times as deep; a
sphere touching a wall plane between two tiles overlaps its copy by at most its wall overlap),
run --steps steps (default 20: the first neighbour build and a few steps, where each code's
memory peaks) once per thread / rank count. Writes DIR/memory.json and DIR/memory.md.
"""

import argparse
import csv
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gfbench.common import core_round_trip  # noqa: E402

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IN_BED3D = os.path.join(SRC, "tools", "lammps", "in.bed3d")

# The model (grainflow's defaults, spelled out so that both codes get the same numbers).
RADIUS, POLY, DENSITY, GAP = 1.0, 0.05, 0.238732414637843, 0.1   # density 3/(4 pi): m = 1 at r = 1
KN, KT, ZETA, MU = 1000.0, 750.0, 1.0, 0.5                         # grains and walls alike
SKIN = 0.3
SEED = 7

# The bed.
SIDE_DIAMETERS = 20          # footprint side for 10^4 spheres (diameters), scaled by sqrt(N / 10^4)
SETTLE_KE = 1e-3             # kinetic energy per sphere, units m g r
SETTLE_SEGMENT = 4000        # steps per settling run (resumed until settled)
SETTLE_MIN = 12000           # settling steps at least (the kinetic energy passes minima on the way)
SETTLE_MAX = 100000          # settling limit (steps)
SETTLE_THREADS = 2           # TBB threads for settling
START_OVERLAP = 0.3          # particles.max_start_overlap of a settled bed
BED_VERSION = 1              # bump when the bed recipe changes

# The validation.
VALIDATE_STEPS = 1000
POUR_GRAINS, POUR_SIDE, POUR_STEPS, POUR_EVERY = 3000, 10, 3000, 100   # POUR_SIDE lattice sites across

WARMUP_STEPS = 100


def log(msg):
    print("bench_3d: " + msg, file=sys.stderr, flush=True)


def die(msg):
    log(msg)
    sys.exit(2)


def int_list(text, what):
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        out = []
    if not out or min(out) < 1:
        die("%s: expected a comma-separated list of positive integers, got %r" % (what, text))
    return out


def spacing():
    """The generator's lattice spacing: 2 r_max (1 + gap)."""
    return 2.0 * RADIUS * (1.0 + POLY) * (1.0 + GAP)


def mass(r):
    return DENSITY * 4.0 / 3.0 * math.pi * r ** 3


# ---------------------------------------------------------------------------------------------
# States: grainflow's final_state.csv / particle files, LAMMPS data files and dumps.

def read_state(path):
    """A state as a dict of numpy arrays x (n x 3), v, w, r, sorted by id if there is one."""
    with open(path) as f:
        lines = [l for l in f if not l.startswith("#")]
    rows = list(csv.DictReader(lines))
    get = lambda k: np.array([float(row.get(k) or 0.0) for row in rows])
    order = np.argsort(get("id"), kind="stable") if rows and "id" in rows[0] else np.arange(len(rows))
    s = {"x": np.column_stack([get("x"), get("y"), get("z")]), "v": np.column_stack([get("vx"), get("vy"), get("vz")]),
         "w": np.column_stack([get("wx"), get("wy"), get("wz")]), "r": get("radius")}
    return {k: a[order] for k, a in s.items()}


def read_lammps_dump(path):
    """write_dump custom: id x y z vx vy vz omegax omegay omegaz radius, sorted by id."""
    with open(path) as f:
        lines = f.readlines()
    start = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS")) + 1
    a = np.array([[float(t) for t in l.split()] for l in lines[start:] if l.strip()])
    a = a[np.argsort(a[:, 0])]
    return {"x": a[:, 1:4], "v": a[:, 4:7], "w": a[:, 7:10], "r": a[:, 10]}


def write_particle_file(path, s):
    """A grainflow particle file (particles.file): x,y,z,radius,vx,vy,vz,wx,wy,wz."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("x,y,z,radius,vx,vy,vz,wx,wy,wz\n")
        for x, r, v, w in zip(s["x"], s["r"], s["v"], s["w"]):
            f.write(",".join("%.17g" % c for c in (x[0], x[1], x[2], r, v[0], v[1], v[2], w[0], w[1], w[2])) + "\n")
    os.replace(tmp, path)


def write_lammps_data(path, s, width, height, depth, title):
    """atom_style sphere: id type diameter density x y z (3D: density per volume, so that LAMMPS's
    mass rho 4/3 pi r^3 is grainflow's), then Velocities: id vx vy vz wx wy wz."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("LAMMPS data file: %s (tools/bench_3d.py)\n\n%d atoms\n1 atom types\n\n" % (title, len(s["r"])))
        f.write("%r %r xlo xhi\n%r %r ylo yhi\n%r %r zlo zhi\n\n" % (-1.0, width + 1.0, -1.0, height, -1.0, depth + 1.0))
        f.write("Atoms # sphere\n\n")
        for i, (x, r) in enumerate(zip(s["x"], s["r"])):
            f.write("%d 1 %.17g %.17g %.17g %.17g %.17g\n" % (i + 1, 2.0 * r, DENSITY, x[0], x[1], x[2]))
        f.write("\nVelocities\n\n")
        for i, (v, w) in enumerate(zip(s["v"], s["w"])):
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n" % (i + 1, v[0], v[1], v[2], w[0], w[1], w[2]))
    os.replace(tmp, path)


def measures(s, width, depth):
    """Contacts, normal elastic energy and kinetic energy of a state, computed from positions
    (the same way for both codes): grain pairs closer than r_i + r_j, wall overlaps with the five
    walls, E_n = sum k_n delta^2 / 2 (the tangential springs' energy is not in it), kinetic
    energy translational + rotational (solid spheres, I = 2/5 m r^2)."""
    x, r = s["x"], s["r"]
    n = len(r)
    # Pairs by sorting along x: only j with x_j - x_i < 2 r_max can touch i.
    order = np.argsort(x[:, 0])
    xs, rs = x[order], r[order]
    reach = 2.0 * r.max()
    ends = np.searchsorted(xs[:, 0], xs[:, 0] + reach, side="right")
    contacts, overlap_sum, e_n = 0, 0.0, 0.0
    block = 512
    for b in range(0, n, block):
        i = np.arange(b, min(n, b + block))
        width_j = int((ends[i] - i).max())
        j = i[:, None] + np.arange(1, width_j + 1)[None, :]
        valid = j < ends[i][:, None]
        j = np.minimum(j, n - 1)
        d = np.linalg.norm(xs[j] - xs[i][:, None, :], axis=2)
        ov = rs[i][:, None] + rs[j] - d
        hit = valid & (ov > 0)
        contacts += int(hit.sum())
        overlap_sum += float(ov[hit].sum())
        e_n += 0.5 * KN * float((ov[hit] ** 2).sum())
    walls = [r - x[:, 1], r - x[:, 0], x[:, 0] + r - width, r - x[:, 2], x[:, 2] + r - depth]
    wall_ov = np.concatenate([w[w > 0] for w in walls])
    m = mass(r)
    ke = float((0.5 * m * (s["v"] ** 2).sum(1)).sum() + (0.5 * 0.4 * m * r * r * (s["w"] ** 2).sum(1)).sum())
    return {"contacts": contacts, "wall_contacts": int(wall_ov.size),
            "mean_overlap": overlap_sum / contacts if contacts else 0.0,
            "elastic_normal": e_n + 0.5 * KN * float((wall_ov ** 2).sum()), "kinetic": ke}


# ---------------------------------------------------------------------------------------------
# Running the codes.

def timed(cmd, log_path, env=None):
    """Runs cmd; returns (exit code, wall seconds)."""
    e = dict(os.environ)
    e.update(env or {})
    t0 = time.perf_counter()
    with open(log_path, "w") as lf:
        rc = subprocess.run(cmd, stdout=lf, stderr=subprocess.STDOUT, env=e).returncode
    return rc, time.perf_counter() - t0


def read_rss(prefix):
    """Peak RSS (KiB) summed over the files /usr/bin/time -o wrote (one per process / rank)."""
    total = 0
    d, base = os.path.split(prefix)
    for name in os.listdir(d):
        if name.startswith(base):
            with open(os.path.join(d, name)) as f:
                vals = [l.strip() for l in f if l.strip().isdigit()]
            total += int(vals[-1]) if vals else 0
    return total


def pin(threads):
    """taskset to the first `threads` CPUs (the same CPUs for both codes)."""
    return ["taskset", "-c", ",".join(str(c) for c in range(threads))] if shutil.which("taskset") else []


def bed_toml(width, height, depth, steps, count=None, file=None, trace_every=None, checkpoint_every=0,
             final_state=True, poly=POLY):
    """A grainflow config: the generated lattice (count) or a particle file, the model above."""
    lines = ["# generated by tools/bench_3d.py", "[simulation]", "dimension = 3", "steps = %d" % steps,
             'integrator = "verlet"', 'detector = "cells"', "trace_every = %d" % (trace_every or max(1, steps)),
             "[particles]"]
    if file:
        lines += ['file = "%s"' % file, "max_start_overlap = %r" % START_OVERLAP]
    else:
        lines += ["count = %d" % count, 'layout = "random"', "gap = %r" % GAP, "seed = %d" % SEED]
    lines += ["radius = %r" % RADIUS, "polydispersity = %r" % poly, "density = %r" % DENSITY,
              "[material]", "kn = %r" % KN, "kt = %r" % KT, "damping = %r" % ZETA, "friction = %r" % MU,
              "[walls]", "kn = %r" % KN, "kt = %r" % KT, "damping = %r" % ZETA, "friction = %r" % MU,
              "[box]", "width = %r" % width, "height = %r" % height, "depth = %r" % depth,
              "bottom = true", "top = false", "left = true", "right = true", "back = true", "front = true",
              "[gravity]", "vector = [0.0, -1.0, 0.0]", "[neighbours]", "skin = %r" % SKIN,
              "[output]", "vtk = false", "checkpoint_every = %d" % checkpoint_every,
              "final_state = %s" % ("true" if final_state else "false"), ""]
    return "\n".join(lines)


def grainflow_run(gf, config, out, steps, threads=1, resume=False):
    """One grainflow run (or resume); returns summary.json plus process wall and peak RSS."""
    if resume:
        cmd = [gf, "resume", out, "--quiet", "--steps", str(steps)]
    else:
        cmd = [gf, "run", config, "--out", out, "--overwrite", "--quiet", "--steps", str(steps)]
    cmd += ["--backend", "tbb", "--threads", str(threads)] if threads > 1 else ["--backend", "serial"]
    os.makedirs(out, exist_ok=True)
    rss = os.path.join(os.path.dirname(out), os.path.basename(out) + ".rss")
    for stale in [p for p in os.listdir(os.path.dirname(out)) if p.startswith(os.path.basename(rss))]:
        os.remove(os.path.join(os.path.dirname(out), stale))
    rc, wall = timed(pin(threads) + ["/usr/bin/time", "-f", "%M", "-o", rss] + cmd, out + ".log",
                     {"OMP_NUM_THREADS": str(threads)})
    if rc != 0:
        with open(out + ".log") as f:
            die("grainflow failed (exit %d): %s\n%s" % (rc, " ".join(cmd), f.read()[-2000:]))
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    s["process_wall"], s["maxrss_kib"] = wall, read_rss(rss)
    return s


class Twin:
    """The LAMMPS twin of a bed: its data file and in.bed3d's variables."""

    def __init__(self, data, state, width, depth, dt):
        m_mean = float(mass(state["r"]).mean())
        self.data, self.n = data, len(state["r"])
        # LAMMPS: F_n = k_n delta - m_eff gamma_n v_n, one gamma_n per unit mass; grainflow:
        # 2 zeta sqrt(k_n m_eff) per contact. Matched for the mean mass: m_eff = m_mean / 2 for
        # two grains, m_mean for a grain on a wall.
        self.gamma_pair = 2.0 * ZETA * math.sqrt(KN / (0.5 * m_mean))
        self.gamma_wall = 2.0 * ZETA * math.sqrt(KN / m_mean)
        self.m_mean = m_mean
        self.vars = {"data": data, "kn": repr(KN), "kt": repr(KT), "gn": repr(self.gamma_pair),
                     "gnw": repr(self.gamma_wall), "mu": repr(MU), "muw": repr(MU), "skin": repr(SKIN),
                     "dt": repr(dt), "width": repr(width), "depth": repr(depth)}

    def run(self, out, steps, ranks=1, every=None, dump=None):
        """One LAMMPS run; returns the loop time, the thermo rows, neighbour builds, process wall, RSS."""
        os.makedirs(out, exist_ok=True)
        screen = os.path.join(out, "screen.txt")
        v = dict(self.vars, steps=str(steps), every=str(every or steps), dumpit="1" if dump else "0", dump=dump or "none")
        lmp = ["lmp", "-in", IN_BED3D, "-log", "none", "-screen", screen, "-nocite"]
        for k, val in v.items():
            lmp += ["-var", k, val]
        rss = os.path.join(out, "rss")
        for stale in [p for p in os.listdir(out) if p.startswith("rss")]:
            os.remove(os.path.join(out, stale))
        if ranks == 1:
            cmd = pin(1) + ["/usr/bin/time", "-f", "%M", "-o", rss + ".0"] + lmp
        else:
            # Each rank under its own /usr/bin/time (the memory of all ranks is summed).
            cmd = ["mpirun", "--allow-run-as-root", "-np", str(ranks), "--bind-to", "core", "sh", "-c",
                   '/usr/bin/time -f %%M -o %s.$OMPI_COMM_WORLD_RANK "$@"' % rss, "sh"] + lmp
        rc, wall = timed(cmd, os.path.join(out, "log.txt"),
                         {"OMP_NUM_THREADS": "1", "OMPI_MCA_btl_vader_single_copy_mechanism": "none"})
        text = open(screen).read() if os.path.exists(screen) else ""
        m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
        if rc != 0 or not m:
            die("LAMMPS failed (exit %d): %s\n%s" % (rc, " ".join(cmd), (text or open(os.path.join(out, "log.txt")).read())[-2000:]))
        rows = [(int(a), float(b) / 2.0, float(c) + float(d)) for a, b, c, d in
                re.findall(r"^\s*(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s*$", text, re.M)]
        nb = re.search(r"Neighbor list builds = (\d+)", text)
        return {"loop": float(m.group(1)), "atoms": int(m.group(4)), "thermo": rows,
                "rebuilds": int(nb.group(1)) if nb else -1, "process_wall": wall, "maxrss_kib": read_rss(rss)}


# ---------------------------------------------------------------------------------------------
# The bed, cached.

def footprint(n):
    return 2.0 * RADIUS * SIDE_DIAMETERS * math.sqrt(n / 1e4)


def lattice_height(n, side):
    across = math.floor(side / spacing())
    return math.ceil(n / (across * across)) * spacing()


def cached_bed(d):
    """A cached bed's directory d (created if new): (path of its bed.json, its metadata or None)."""
    meta_path = os.path.join(d, "bed.json")
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            return meta_path, json.load(f)
    os.makedirs(d, exist_ok=True)
    return meta_path, None


def make_bed(gf, cache, n):
    """The settled bed of n spheres: {csv (particle file), width, depth, height, ...}, cached."""
    d = os.path.join(cache, "bed-v%d-n%d" % (BED_VERSION, n))
    meta_path, meta = cached_bed(d)
    if meta:
        return meta
    side = footprint(n)
    height = lattice_height(n, side) + 20.0
    cfg = os.path.join(d, "settle.toml")
    with open(cfg, "w") as f:
        f.write(bed_toml(side, height, side, SETTLE_SEGMENT, count=n, trace_every=1000, checkpoint_every=SETTLE_SEGMENT))
    run = os.path.join(d, "settle")
    t0, done = time.time(), 0
    while True:
        s = grainflow_run(gf, cfg, run, SETTLE_SEGMENT, SETTLE_THREADS, resume=done > 0)
        done += SETTLE_SEGMENT
        ke = s["kinetic_energy"] / n
        log("bed %d spheres: %d settling steps, kinetic energy per sphere %.2e (%.0f s)" % (n, done, ke, time.time() - t0))
        if (ke < SETTLE_KE and done >= SETTLE_MIN) or done >= SETTLE_MAX:
            break
    state = read_state(os.path.join(run, "final_state.csv"))
    path = os.path.join(d, "bed.csv")
    write_particle_file(path, state)
    top = float((state["x"][:, 1] + state["r"]).max())
    meta = {"grains": n, "csv": path, "width": side, "depth": side, "bed_height": top,
            "height": 2.0 * top + 20.0, "settle_steps": done, "kinetic_per_grain": ke, "dt": s["dt"],
            "settle_seconds": round(time.time() - t0, 1)}
    with open(meta_path, "w") as f:
        json.dump(meta, f, indent=1)
    shutil.rmtree(run, ignore_errors=True)  # keep the cache small
    return meta


def tile_bed(cache, base, n):
    """The bed of n spheres tiled from the settled bed `base` (n a multiple of its size), cached."""
    k = n // base["grains"]
    if k < 1 or k * base["grains"] != n:
        die("--memory %d: a multiple of the %d-sphere bed" % (n, base["grains"]))
    kz = next(z for z in range(int(math.isqrt(k)), 0, -1) if k % z == 0)
    kx = k // kz
    d = os.path.join(cache, "bed-v%d-n%d-tiled" % (BED_VERSION, n))
    meta_path, meta = cached_bed(d)
    if meta:
        return meta
    s = read_state(base["csv"])
    parts = {key: [] for key in s}
    for ix in range(kx):
        for iz in range(kz):
            x = s["x"].copy()
            x[:, 0] += ix * base["width"]
            x[:, 2] += iz * base["depth"]
            parts["x"].append(x)
            for key in ("v", "w", "r"):
                parts[key].append(s[key])
    state = {key: np.concatenate(v) for key, v in parts.items()}
    path = os.path.join(d, "bed.csv")
    write_particle_file(path, state)
    meta = dict(base, grains=n, csv=path, width=kx * base["width"], depth=kz * base["depth"], tiles=[kx, kz],
                tiled_from=base["csv"])
    with open(meta_path, "w") as f:
        json.dump(meta, f, indent=1)
    return meta


def memory_main(gf, cache, out, n, threads, steps, info):
    """Peak RSS of grainflow and LAMMPS on the tiled bed of n spheres."""
    base = make_bed(gf, cache, 100000)
    bed = tile_bed(cache, base, n)
    cfg, twin, dt, _ = bed_inputs(gf, cache, bed, steps)
    log("bed %d spheres: %s (%d x %d tiles of the 10^5 bed), box %.1f x %.1f" % (
        n, bed["csv"], bed["tiles"][0], bed["tiles"][1], bed["width"], bed["depth"]))
    work = os.path.join(out, "runs")
    rows = []
    for t in threads:
        s = grainflow_run(gf, cfg, os.path.join(work, "grainflow-n%d-t%d" % (n, t)), steps, t)
        r = twin.run(os.path.join(work, "lammps-n%d-t%d" % (n, t)), steps, t)
        rows.append({"threads": t, "gf_rss_kib": s["maxrss_kib"], "lmp_rss_kib": r["maxrss_kib"],
                     "gf_loop": s["wall_seconds"], "lmp_loop": r["loop"], "gf_contacts": s["contacts"],
                     "lmp_contacts": r["thermo"][-1][1]})
        log("memory N=%d T=%d: grainflow %.0f MiB, LAMMPS %.0f MiB" % (n, t, s["maxrss_kib"] / 1024, r["maxrss_kib"] / 1024))
    info["load_end"] = os.getloadavg()
    with open(os.path.join(out, "memory.json"), "w") as f:
        json.dump({"info": info, "bed": bed, "runs": rows}, f, indent=1, default=str)
    lines = ["# grainflow vs LAMMPS, peak memory on %d spheres (tools/bench_3d.py --memory)" % n, "",
             "- command: `%s`" % info["command"], "- date: %s; LAMMPS %s" % (info["date"], info["lammps"]),
             "- the settled 10^5 bed tiled %d x %d (box %.1f x %.1f x %.1f), %d steps per run; peak RSS from "
             "/usr/bin/time -f %%M, summed over MPI ranks" % (bed["tiles"][0], bed["tiles"][1], bed["width"],
                                                               bed["height"], bed["depth"], steps), "",
             "| threads / ranks | grainflow peak RSS (MiB) | LAMMPS peak RSS (MiB) | grainflow / LAMMPS | bytes per sphere gf / "
             "LAMMPS | contacts gf / LAMMPS | loop s gf / LAMMPS |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append("| %d | %.0f | %.0f | %.2f | %.0f / %.0f | %d / %d | %.2f / %.2f |" % (
            r["threads"], r["gf_rss_kib"] / 1024, r["lmp_rss_kib"] / 1024, r["gf_rss_kib"] / r["lmp_rss_kib"],
            1024 * r["gf_rss_kib"] / n, 1024 * r["lmp_rss_kib"] / n, r["gf_contacts"], r["lmp_contacts"], r["gf_loop"],
            r["lmp_loop"]))
    with open(os.path.join(out, "memory.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def bed_inputs(gf, cache, bed, steps):
    """The benchmark config (no output in the loop) and the LAMMPS twin of a bed; dt is grainflow's."""
    n = bed["grains"]
    d = os.path.dirname(bed["csv"])
    cfg = os.path.join(d, "bench.toml")
    with open(cfg, "w") as f:
        f.write(bed_toml(bed["width"], bed["height"], bed["depth"], steps, file=bed["csv"], final_state=False))
    probe = grainflow_run(gf, cfg, os.path.join(d, "probe"), 0)
    state = read_state(bed["csv"])
    data = os.path.join(d, "bed.data")
    if not os.path.exists(data):
        write_lammps_data(data, state, bed["width"], bed["height"], bed["depth"], "settled bed of %d spheres" % n)
    return cfg, Twin(data, state, bed["width"], bed["depth"], probe["dt"]), probe["dt"], state


# ---------------------------------------------------------------------------------------------
# Validation.

def rel(a, b):
    return (a - b) / abs(b) if b else float("nan")


def validate_settled(gf, work, bed, cfg, twin):
    """(a): VALIDATE_STEPS steps from the settled bed, 1 thread / 1 rank, final states compared."""
    w, dpt = bed["width"], bed["depth"]
    gdir = os.path.join(work, "val-bed-gf")
    text = open(cfg).read().replace("final_state = false", "final_state = true")
    vcfg = os.path.join(work, "val-bed.toml")
    with open(vcfg, "w") as f:
        f.write(text)
    g = grainflow_run(gf, vcfg, gdir, VALIDATE_STEPS)
    dump = os.path.join(work, "val-bed-lmp.dump")
    l = twin.run(os.path.join(work, "val-bed-lmp"), VALIDATE_STEPS, dump=dump)
    start = measures(read_state(bed["csv"]), w, dpt)
    gm = measures(read_state(os.path.join(gdir, "final_state.csv")), w, dpt)
    lm = measures(read_lammps_dump(dump), w, dpt)
    gx, lx = read_state(os.path.join(gdir, "final_state.csv"))["x"], read_lammps_dump(dump)["x"]
    return {"steps": VALIDATE_STEPS, "start": start, "grainflow": gm, "lammps": lm,
            "grainflow_own": {"contacts": g["contacts"], "wall_contacts": g["wall_contacts"], "kinetic": g["kinetic_energy"]},
            "lammps_own": {"contacts": l["thermo"][-1][1], "kinetic": l["thermo"][-1][2]},
            "rms_position_difference": float(np.sqrt(((gx - lx) ** 2).sum(1).mean()))}


def read_trace(path):
    with open(path) as f:
        rows = list(csv.DictReader(l for l in f if not l.startswith("#")))
    return [(int(r["step"]), float(r["contacts"]), float(r["kinetic_energy"])) for r in rows]


def validate_pour(gf, work, poly=POLY):
    """(b): the unsettled lattice of POUR_GRAINS spheres poured POUR_STEPS steps by both codes.

    grainflow's velocity Verlet starts with zero stored accelerations, so its first half kick
    leaves out the initial forces (here gravity alone: the lattice has no contacts): its
    velocities lag LAMMPS's by g dt / 2 for as long as a sphere falls freely. LAMMPS is run twice:
    from the same state, and with v0 - a0 dt / 2 (a0 = g), which makes velocity Verlet take
    grainflow's first step exactly; the second run compares the contact models."""
    tag = "pour-p%g" % poly
    side = POUR_SIDE * spacing()
    height = lattice_height(POUR_GRAINS, side) + 20.0
    gen = os.path.join(work, tag + "-gen.toml")
    with open(gen, "w") as f:
        f.write(bed_toml(side, height, side, 0, count=POUR_GRAINS, poly=poly))
    g0 = grainflow_run(gf, gen, os.path.join(work, tag + "-gen"), 0)
    start = read_state(os.path.join(work, tag + "-gen", "final_state.csv"))
    m0 = measures(start, side, side)
    if m0["contacts"] or m0["wall_contacts"]:
        die("the pour's lattice has contacts at the start (%d, %d walls): a0 is not g" % (m0["contacts"], m0["wall_contacts"]))
    pfile = os.path.join(work, tag + "-start.csv")
    write_particle_file(pfile, start)
    cfg = os.path.join(work, tag + ".toml")
    with open(cfg, "w") as f:
        f.write(bed_toml(side, height, side, POUR_STEPS, file=pfile, trace_every=POUR_EVERY, poly=poly))
    gdir = os.path.join(work, tag + "-gf")
    g = grainflow_run(gf, cfg, gdir, POUR_STEPS)
    if abs(g["dt"] - g0["dt"]) > 1e-15 * g0["dt"]:
        die("the pour's dt changed between the generated and the file start (%r vs %r)" % (g0["dt"], g["dt"]))
    gt = {s: (c, k) for s, c, k in read_trace(os.path.join(gdir, "trace.csv"))}
    out = {"grains": POUR_GRAINS, "poly": poly, "side": side, "dt": g["dt"], "steps": POUR_STEPS, "every": POUR_EVERY,
           "grainflow_final": measures(read_state(os.path.join(gdir, "final_state.csv")), side, side)}
    shifted = dict(start, v=start["v"] - np.array([0.0, -1.0, 0.0]) * 0.5 * g["dt"])
    for key, st in (("same_start", start), ("shifted_start", shifted)):
        data = os.path.join(work, "%s-%s.data" % (tag, key))
        write_lammps_data(data, st, side, height, side, "unsettled lattice of %d spheres" % POUR_GRAINS)
        twin = Twin(data, st, side, side, g["dt"])
        dump = os.path.join(work, "%s-%s-lmp.dump" % (tag, key))
        l = twin.run(os.path.join(work, "%s-%s-lmp" % (tag, key)), POUR_STEPS, every=POUR_EVERY, dump=dump)
        # step, contacts grainflow / LAMMPS, kinetic energy grainflow / LAMMPS
        out[key] = {"trace": [(s, gt[s][0], c, gt[s][1], k) for s, c, k in l["thermo"] if s in gt],
                    "final": measures(read_lammps_dump(dump), side, side)}
        out["gamma_n_pair"], out["gamma_n_wall"] = twin.gamma_pair, twin.gamma_wall
    return out


# ---------------------------------------------------------------------------------------------
# The report.

def fmt_validation(v):
    out = []
    a = v.get("settled")
    if a:
        out += ["### (a) settled bed of %d spheres, %d steps from the cached state (1 thread / 1 rank)" % (
            a["grains"], a["steps"]), "",
            "| measure (from the final positions, computed the same way) | start | grainflow | LAMMPS | LAMMPS vs grainflow |",
            "|---|---:|---:|---:|---:|"]
        for k, label in (("contacts", "grain-grain contacts"), ("wall_contacts", "wall contacts"),
                         ("mean_overlap", "mean grain-grain overlap"), ("elastic_normal", "normal elastic energy k_n delta^2/2"),
                         ("kinetic", "kinetic energy (trans. + rot.)")):
            out.append("| %s | %.6g | %.6g | %.6g | %+.3f %% |" % (label, a["start"][k], a["grainflow"][k], a["lammps"][k],
                                                                  100 * rel(a["lammps"][k], a["grainflow"][k])))
        out += ["", "Codes' own counts at the end: grainflow contacts %d, wall contacts %d, kinetic energy %.4g; LAMMPS "
                "contact/atom / 2 = %d, ke + erotate/sphere = %.4g. RMS position difference between the two final "
                "states: %.3g radii." % (a["grainflow_own"]["contacts"], a["grainflow_own"]["wall_contacts"],
                                          a["grainflow_own"]["kinetic"], a["lammps_own"]["contacts"],
                                          a["lammps_own"]["kinetic"], a["rms_position_difference"]), ""]
    for b in v.get("pour", []):
        out += ["### (b) pour of %d spheres (polydispersity %g) from the unsettled lattice (box side %.2f, dt %.6g)" % (
            b["grains"], b["poly"], b["side"], b["dt"]), "",
            "LAMMPS from the same state, and from v0 - g dt/2 (grainflow's first half kick, see below); "
            "differences are LAMMPS vs grainflow.", "",
            "| step | contacts grainflow | LAMMPS same start | diff | LAMMPS shifted start | diff | kinetic energy "
            "grainflow | LAMMPS same start | diff | LAMMPS shifted start | diff |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        pct = lambda x, y: ("%+.2f %%" % (100 * rel(x, y))) if y else "-"
        for (s, cg, c0, kg, k0), (_, _, c1, _, k1) in zip(b["same_start"]["trace"], b["shifted_start"]["trace"]):
            if s == 0 or s % (2 * b["every"]):
                continue
            out.append("| %d | %d | %d | %s | %d | %s | %.6g | %.6g | %s | %.6g | %s |" % (
                s, cg, c0, pct(c0, cg), c1, pct(c1, cg), kg, k0, pct(k0, kg), k1, pct(k1, kg)))
        gm, l0, l1 = b["grainflow_final"], b["same_start"]["final"], b["shifted_start"]["final"]
        out += ["", "Final states at step %d (grainflow / LAMMPS same start / shifted start): contacts %d / %d / %d, wall "
                "contacts %d / %d / %d, mean overlap %.5g / %.5g / %.5g, normal elastic energy %.5g / %.5g / %.5g." % (
                    b["steps"], gm["contacts"], l0["contacts"], l1["contacts"], gm["wall_contacts"], l0["wall_contacts"],
                    l1["wall_contacts"], gm["mean_overlap"], l0["mean_overlap"], l1["mean_overlap"],
                    gm["elastic_normal"], l0["elastic_normal"], l1["elastic_normal"]), ""]
    return out


def fmt_bench(res):
    out = ["| spheres | threads / ranks | grainflow particle-steps/s (min..max) | LAMMPS particle-steps/s (min..max) | "
           "ratio grainflow/LAMMPS | target 1.5x | peak RSS grainflow / LAMMPS (MiB) | neighbour builds gf / LAMMPS |",
           "|---:|---:|---:|---:|---:|:---:|---:|---:|"]
    for r in res:
        g, l = r["grainflow"], r["lammps"]
        ratio = g["pps"] / l["pps"]
        out.append("| %s | %d | %.3g (%.3g..%.3g) | %.3g (%.3g..%.3g) | %.2f | %s | %.0f / %.0f | %d / %d |" % (
            "{:,}".format(r["grains"]), r["threads"], g["pps"], g["pps_min"], g["pps_max"], l["pps"], l["pps_min"],
            l["pps_max"], ratio, "met" if ratio >= 1.5 else "not met", g["rss"] / 1024, l["rss"] / 1024,
            g["rebuilds"], l["rebuilds"]))
    return out


def summarise(runs, n, steps):
    pps = [n * steps / r["loop"] for r in runs]
    return {"pps": statistics.median(pps), "pps_min": min(pps), "pps_max": max(pps),
            "loop": statistics.median(r["loop"] for r in runs), "rss": max(r["rss"] for r in runs),
            "rebuilds": runs[-1]["rebuilds"], "runs": runs}


# ---------------------------------------------------------------------------------------------

def lammps_version():
    m = re.search(r"Simulator - (.*?)\s*$", subprocess.run(["lmp", "-h"], capture_output=True, text=True).stdout, re.M)
    return m.group(1) if m else "?"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grains", default="10000,100000", help="bed sizes (comma-separated)")
    ap.add_argument("--threads", default="1,2", help="grainflow threads = LAMMPS MPI ranks (comma-separated)")
    ap.add_argument("--steps", type=int, default=1000, help="timed steps per run")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds")
    ap.add_argument("--out", default="out/bench_3d", help="results directory")
    ap.add_argument("--grainflow", default=os.path.join(SRC, "build", "grainflow"), help="the grainflow binary")
    ap.add_argument("--no-validate", action="store_true", help="skip the validation of the twin")
    ap.add_argument("--memory", type=int, metavar="N", help="only the peak RSS of both codes on N spheres (the 10^5 "
                    "bed tiled; N a multiple of 10^5)")
    a = ap.parse_args(argv)
    if a.memory and a.steps == 1000:
        a.steps = 20
    grains = int_list(a.grains, "--grains")
    threads = int_list(a.threads, "--threads")
    if a.steps < 1 or a.repeats < 1:
        die("--steps and --repeats must be positive (got %d, %d)" % (a.steps, a.repeats))
    gf = os.path.abspath(a.grainflow)
    if not (os.path.isfile(gf) and os.access(gf, os.X_OK)):
        die("--grainflow %s: not an executable file" % a.grainflow)
    for tool in ("lmp", "/usr/bin/time") + (("mpirun",) if max(threads) > 1 else ()):
        if not shutil.which(tool):
            die("%s not found (LAMMPS: apt-get install lammps; mpirun: openmpi-bin; /usr/bin/time: time)" % tool)
    if max(threads) > (os.cpu_count() or 1):
        die("--threads %d: more than the %d CPUs" % (max(threads), os.cpu_count() or 1))
    cache = os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "grainflow-bench", "3d")
    out = os.path.abspath(a.out)
    work = os.path.join(out, "runs")
    os.makedirs(work, exist_ok=True)
    os.makedirs(cache, exist_ok=True)
    info = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_start": os.getloadavg(),
            "lammps": lammps_version(),
            "command": " ".join([os.path.relpath(sys.argv[0], SRC) if argv is None else "tools/bench_3d.py"] + (sys.argv[1:] if argv is None else argv)),
            "steps": a.steps, "repeats": a.repeats, "core_rtt_start": core_round_trip(gf)}
    if a.memory:
        return memory_main(gf, cache, out, a.memory, threads, a.steps, info)

    beds = {}
    for n in grains:
        bed = make_bed(gf, cache, n)
        cfg, twin, dt, _ = bed_inputs(gf, cache, bed, a.steps)
        beds[n] = (bed, cfg, twin)
        log("bed %d spheres: %s, side %.1f, height %.1f, dt %.6g, gamma_n %.4g (pairs) %.4g (walls)" % (
            n, bed["csv"], bed["width"], bed["bed_height"], dt, twin.gamma_pair, twin.gamma_wall))
    info["beds"] = {n: dict(b[0], dt=b[2].vars["dt"], gamma_n_pair=b[2].gamma_pair, gamma_n_wall=b[2].gamma_wall,
                            m_mean=b[2].m_mean) for n, b in beds.items()}

    validation = {}
    if not a.no_validate:
        bed, cfg, twin = beds[grains[0]]
        validation["settled"] = dict(validate_settled(gf, work, bed, cfg, twin), grains=grains[0])
        log("validation (a) done")
        # Polydisperse as the bed, and monodisperse (LAMMPS's one gamma_n per unit mass is then
        # exact for every pair: what remains is the walls' clamp and the tangential history).
        validation["pour"] = [validate_pour(gf, work), validate_pour(gf, work, poly=0.0)]
        log("validation (b) done")

    # Interleaved rounds: every (N, threads) pair as gf, LAMMPS in one round, after a warm-up.
    jobs = [(n, t, code) for n in grains for t in threads for code in ("grainflow", "lammps")]
    runs = {j: [] for j in jobs}

    def one(job, steps):
        n, t, code = job
        bed, cfg, twin = beds[n]
        d = os.path.join(work, "%s-n%d-t%d" % (code, n, t))
        if code == "grainflow":
            s = grainflow_run(gf, cfg, d, steps, t)
            return {"loop": s["wall_seconds"], "rss": s["maxrss_kib"], "rebuilds": s["neighbour_rebuilds"],
                    "contacts": s["contacts"], "process_wall": s["process_wall"], "load1": os.getloadavg()[0]}
        r = twin.run(d, steps, t)
        return {"loop": r["loop"], "rss": r["maxrss_kib"], "rebuilds": r["rebuilds"], "contacts": r["thermo"][-1][1],
                "process_wall": r["process_wall"], "load1": os.getloadavg()[0]}

    for j in jobs:
        one(j, WARMUP_STEPS)
    for rep in range(a.repeats):
        for j in jobs:
            r = one(j, a.steps)
            runs[j].append(r)
            log("round %d/%d %-9s N=%d T=%d: loop %.3f s, %.3g particle-steps/s, RSS %.0f MiB" % (
                rep + 1, a.repeats, j[2], j[0], j[1], r["loop"], j[0] * a.steps / r["loop"], r["rss"] / 1024))
    info["load_end"] = os.getloadavg()
    info["core_rtt_end"] = core_round_trip(gf)
    res = [{"grains": n, "threads": t, "grainflow": summarise(runs[(n, t, "grainflow")], n, a.steps),
            "lammps": summarise(runs[(n, t, "lammps")], n, a.steps)} for n in grains for t in threads]

    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump({"info": info, "validation": validation, "bench": res}, f, indent=1, default=str)
    lines = ["# grainflow vs LAMMPS, 3D settled bed (tools/bench_3d.py)", "",
             "- command: `%s`" % info["command"], "- date: %s; LAMMPS %s (%s)" % (info["date"], info["lammps"], shutil.which("lmp")),
             "- load (1/5/15 min): %.2f %.2f %.2f at start, %.2f %.2f %.2f at end" % (tuple(info["load_start"]) + tuple(info["load_end"])),
             "- core-to-core round trip: %s ns at start, %s ns at end (tools/core_latency.cpp)" % (info["core_rtt_start"], info["core_rtt_end"]),
             "- %d steps per run, median of %d interleaved rounds; rate = spheres x steps / wall time of the step loop" % (a.steps, a.repeats), ""]
    lines += fmt_bench(res) + [""] + fmt_validation(validation)
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
