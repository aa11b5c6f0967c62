"""The `shaken` subcommand (issue 12): grainflow's shaken Brazil-nut sample against its LAMMPS
twin (tools/lammps/in.shaken). Both start from the sample's settled bed (its state after the
settling steps, written by grainflow as final_state.csv with velocities and spins, and as a LAMMPS
data file with the intruder as type 2) and run --steps shaken steps at grainflow's dt; a traced
validation run of each (kinetic energy with rotation, contacts, wall contacts, the grains' centre
of mass, the intruder) is compared step by step before the trajectories go chaotic and by its
means over the second cycle, against tolerances stated here before the runs; then the step loops
are timed, 1 and 2 workers, interleaved. Written to shaken_twin.md, shaken_twin.csv (the traced
comparison) and shaken_twin_timing.csv."""

import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import tomllib

from .common import HERE, SRC, die, fmt, header_lines, int_list, log, run_timed, tail, write_csv, write_md
from .grainflow_jobs import Job, MpiJob, has_mpi, measure
from .lammps import LammpsJob, lammps_gamma_n, lammps_info

SAMPLE = os.path.join(SRC, "samples", "brazil_nut.toml")
INTRUDER = 2.0        # a grain of more than this x the median radius is the intruder (engine/io/setup.cpp)
TRACE_EVERY = 10      # traced steps of the validation runs
EARLY_STEPS = 1000    # the step-by-step window, before the trajectories go chaotic
TABLE_EVERY = 100     # rows of the step-by-step table in shaken_twin.md
CSV_EVERY = 50        # rows of shaken_twin.csv
# The tolerances, stated before the runs (issue 12): at every traced step in (0, EARLY_STEPS] the
# kinetic energy and the grain-grain contacts of the twin within EARLY_TOL of grainflow's
# (relative); over the second shaking cycle the means of the kinetic energy, the contacts and the
# grains' centre-of-mass height above the floor within CYCLE_TOL (relative).
EARLY_TOL = 0.01
CYCLE_TOL = 0.03
# The observers are off in the timed runs of both codes (traced once at the end), as in in.bed.
TIMING_SETS = ["simulation.energy_budget=false", "observe.convection_nx=0", "observe.convection_ny=0"]


def grainflow(ctx, out, steps, sets, log_name):
    cmd = [ctx.grainflow, "run", SAMPLE, "--out", out, "--overwrite", "--quiet", "--steps", str(steps)]
    for s in sets:
        cmd += ["--set", s]
    os.makedirs(out, exist_ok=True)
    logf = os.path.join(os.path.dirname(out), log_name)
    rc, _, _, _ = run_timed(cmd, 1, ctx.pin, logf)
    if rc != 0:
        die("grainflow failed (%s):\n%s" % (" ".join(cmd), tail(logf)))
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def effective_config(ctx, sets):
    """The sample's configuration with every default filled in (`grainflow config`)."""
    cmd = [ctx.grainflow, "config", SAMPLE]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        die("`%s` failed: %s" % (" ".join(cmd), r.stderr.strip()))
    return tomllib.loads(r.stdout)


def wall_law(cfg, wall):
    """One wall's law: [walls.WALL] over [walls] (which defaults to [material])."""
    law = {k: v for k, v in cfg["walls"].items() if not isinstance(v, dict)}
    law.update(cfg["walls"].get(wall, {}))
    return law


def read_bed(path):
    """final_state.csv: (id, x, y, vx, vy, omega, radius) in id order."""
    with open(path) as f:
        rows = [(int(r["id"]), float(r["x"]), float(r["y"]), float(r["vx"]), float(r["vy"]), float(r["omega"]),
                 float(r["radius"])) for r in csv.DictReader(l for l in f if not l.startswith("#"))]
    return sorted(rows)


def write_data(path, bed, rho, width, ylo, yhi, big):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("LAMMPS data file: the settled bed of samples/brazil_nut.toml (tools/bench.py shaken)\n\n")
        f.write("%d atoms\n2 atom types\n\n" % len(bed))
        f.write("%r %r xlo xhi\n%r %r ylo yhi\n-0.5 0.5 zlo zhi\n\n" % (-2.0, width + 2.0, ylo, yhi))
        f.write("Atoms # sphere\n\n")
        for i, x, y, _, _, _, r in bed:
            f.write("%d %d %.17g %.17g %.17g %.17g 0\n" % (i + 1, 2 if r > big else 1, 2.0 * r, rho, x, y))
        f.write("\nVelocities\n\n")
        for i, _, _, vx, vy, w, _ in bed:
            f.write("%d %.17g %.17g 0 0 0 %.17g\n" % (i + 1, vx, vy, w))
    os.replace(tmp, path)


class Twin:
    """The settled bed, both codes' settings and the LAMMPS variables."""

    def __init__(self, ctx, work, sets=(), bed_from=None, seed=None):
        self.work = work
        os.makedirs(work, exist_ok=True)
        if bed_from:  # a variant of a twin: its settled bed
            self.settle_summary, self.csv = bed_from.settle_summary, bed_from.csv
        else:
            settle = os.path.join(work, "settle")
            # As tools/bench_shaken.py: the settling steps with the box at rest; another seed is
            # another pour (an ensemble member), else the sample's.
            pour = ["particles.seed=%d" % seed] if seed is not None else []
            self.settle_summary = grainflow(ctx, settle, 8000, ["output.vtk=false", "output.checkpoint_every=0",
                                                                "shaking.gamma=0"] + pour, "settle.log")
            self.csv = os.path.join(settle, "final_state.csv")
        self.sets = ['particles.file="%s"' % self.csv, "shaking.start_steps=0", "output.vtk=false",
                     "output.checkpoint_every=0", "output.final_state=false"] + list(sets)
        cfg = self.cfg = effective_config(ctx, self.sets)
        sim, mat, sh = cfg["simulation"], cfg["material"], cfg["shaking"]
        if sim["integrator"] != "verlet" or mat["law"] != "linear":
            die("the twin is the linear law with velocity Verlet (the sample's); got %s, %s" % (
                sim["integrator"], mat["law"]))
        walls = {w: wall_law(cfg, w) for w in ("bottom", "left", "right")}
        for w, law in list(walls.items()) + [("material", mat)]:
            if law.get("tangential_damping", 0.0) != 0.0:
                die("%s: tangential_damping != 0 has no gran/hooke/history twin (gamma_t is per unit mass)" % w)
        if walls["left"] != walls["right"]:
            die("the twin's side walls share one fix: [walls.left] and [walls.right] must agree")
        if cfg["box"]["top"] or not all(cfg["box"][w] for w in ("bottom", "left", "right")):
            die("the twin is a box with a floor, two side walls and an open top")
        if list(cfg["gravity"]["vector"]) != [0.0, -1.0]:
            die("the twin's gravity is (0, -1)")
        self.walls, self.mat = walls, mat
        self.dt = self.settle_summary["dt"]
        self.skin = cfg["neighbours"]["skin"]
        self.width = cfg["box"]["width"]
        self.rho = cfg["particles"]["density"]
        self.period = sh["period"] if "period" in sh else sh["period_steps"] * self.dt
        omega = 2.0 * math.pi / self.period
        self.amp = sh["amplitude"] if "amplitude" in sh else sh["gamma"] * 1.0 / omega ** 2
        if sh["start_phase"] != 0.75:
            die("LAMMPS's wiggle starts at rest at the bottom of the stroke: grainflow's start_phase 0.75")
        self.period_steps = int(round(self.period / self.dt))
        bed = self.bed = read_bed(self.csv)
        radii = sorted(r for *_, r in bed)
        big = INTRUDER * radii[len(radii) // 2]
        self.intruder = [b for b in bed if b[6] > big]
        if len(self.intruder) != 1:
            die("expected one intruder in the settled bed, found %d" % len(self.intruder))
        grains = [b for b in bed if b[6] <= big]
        mass = lambda r: self.rho * math.pi * r * r
        self.m_mean = statistics.fmean(mass(b[6]) for b in grains)
        self.m_grains = sum(mass(b[6]) for b in grains)
        self.m_intruder = mass(self.intruder[0][6])
        ymax = max(b[2] + b[6] for b in bed)
        self.data = os.path.join(work, "shaken.data")
        write_data(self.data, bed, self.rho, self.width, -5.0, cfg["box"]["height"] + 2.0 * self.amp + 2.0 * ymax, big)
        # LAMMPS's damping is per unit effective mass: 2 zeta sqrt(kn / m_eff) with m_eff of two
        # mean grains for pairs (the intruder's pairs too), of a mean grain or the intruder on a wall.
        zeta = lambda law, m: lammps_gamma_n(_Law(law), m)
        fl, sd = walls["bottom"], walls["left"]
        self.variables = {
            "data": self.data, "rho": repr(self.rho), "kn": repr(mat["kn"]), "kt": repr(mat["kt"]),
            "gn": repr(zeta(mat, 0.5 * self.m_mean)), "mu": repr(mat["friction"]),
            "knf": repr(fl["kn"]), "ktf": repr(fl["kt"]), "gnf": repr(zeta(fl, self.m_mean)),
            "gnfi": repr(zeta(fl, self.m_intruder)), "muf": repr(fl["friction"]),
            "kns": repr(sd["kn"]), "kts": repr(sd["kt"]), "gns": repr(zeta(sd, self.m_mean)),
            "gnsi": repr(zeta(sd, self.m_intruder)), "mus": repr(sd["friction"]),
            "skin": repr(self.skin), "dt": repr(self.dt), "width": repr(self.width), "amp": repr(self.amp),
            "period": repr(self.period)}
        m_pair_intruder = self.m_intruder * self.m_mean / (self.m_intruder + self.m_mean)
        self.intruder_pair_zeta = mat["damping"] * math.sqrt(m_pair_intruder / (0.5 * self.m_mean))

    def inp(self):
        return os.path.join(HERE, "lammps", "in.shaken")


class _Law:
    """lammps_gamma_n's view of one law's kn and damping ratio."""

    def __init__(self, law):
        self.kn, self.damping = law["kn"], law["damping"]


def com_small(tw, pe, iy):
    """The grains' centre of mass (y) from grainflow's potential energy sum m g y, without the intruder's."""
    return (pe - tw.m_intruder * iy) / tw.m_grains


# The diagnosis (--diagnose): the same validation with one part of the law switched off in both
# codes, to find which part the difference comes from.
VARIANTS = (("frictionless walls", ["walls.friction=0"]),
            ("frictionless side walls", ["walls.left.friction=0", "walls.right.friction=0"]),
            ("frictionless floor", ["walls.bottom.friction=0"]),
            ("frictionless grain pairs", ["material.friction=0"]),
            ("no friction at all", ["material.friction=0", "walls.friction=0"]))


# The twin validated as a model: grainflow with LAMMPS's three conventions, each one of its
# options, on the same settled bed against the same LAMMPS input. With all three the two codes
# integrate the same equations; each alone shows its share of the sample model's difference.
# With the damping matched the intruder's wall fixes take the grains' damping per unit mass, as
# a single wall fix would (grainflow's damping_per_mass is per wall, not per grain).
MATCHED = (("all three", ("lever", "walls", "damping")), ("lever arms only", ("lever",)),
           ("wall velocity only", ("walls",)), ("damping only", ("damping",)))


def matched_sets(tw, parts):
    """grainflow's --set for LAMMPS's conventions: radius lever arms, the walls' velocity at
    t + dt, the normal damping per unit effective mass of in.shaken."""
    v, s = tw.variables, []
    if "lever" in parts:
        s.append('material.lever_arm="radius"')
    if "walls" in parts:
        s.append('shaking.wall_velocity="end_of_step"')
    if "damping" in parts:
        s += ["material.damping=0", "material.damping_per_mass=%s" % v["gn"]]
        for w, g in (("bottom", "gnf"), ("left", "gns"), ("right", "gns")):
            s += ["walls.%s.damping=0" % w, "walls.%s.damping_per_mass=%s" % (w, v[g])]
    return s


def matched_twin(ctx, tw, work, parts):
    mt = Twin(ctx, work, matched_sets(tw, parts), bed_from=tw)
    mt.variables = dict(tw.variables, data=mt.data)
    if "damping" in parts:
        mt.variables.update(gnfi=tw.variables["gnf"], gnsi=tw.variables["gns"])
    return mt


def validate(ctx, tw, steps):
    """The traced runs: grainflow serial and LAMMPS on one rank, every TRACE_EVERY steps; rows of
    (step, floor, grainflow's and LAMMPS's kinetic energy, contacts, wall contacts, grains' centre
    of mass y, intruder y)."""
    out = os.path.join(tw.work, "validate-grainflow")
    s = grainflow(ctx, out, steps, tw.sets + ["simulation.trace_every=%d" % TRACE_EVERY], "validate-grainflow.log")
    with open(os.path.join(out, "trace.csv")) as f:
        g = {int(r["step"]): r for r in csv.DictReader(l for l in f if not l.startswith("#"))}
    screen = os.path.join(tw.work, "validate-lammps.txt")
    cmd = [shutil.which("lmp"), "-in", tw.inp(), "-log", "none", "-screen", screen]
    for k, val in dict(tw.variables, every=str(TRACE_EVERY), steps=str(steps)).items():
        cmd += ["-var", k, val]
    logf = os.path.join(tw.work, "validate-lammps.log")
    rc, _, _, _ = run_timed(cmd, 1, ctx.pin, logf, {"OMP_NUM_THREADS": "1"})
    with open(screen) as f:
        text = f.read()
    if rc != 0 or "Loop time" not in text:
        die("the LAMMPS twin failed on the validation run (%s):\n%s%s" % (" ".join(cmd), text[-1500:], tail(logf)))
    lmp = {}
    body = text.split("Step c_csum", 1)[1].split("Loop time", 1)[0]
    for line in body.splitlines()[1:]:
        p = line.split()
        try:
            if len(p) == 8:
                lmp[int(p[0])] = [float(v) for v in p[1:]]
        except ValueError:
            continue  # a warning between the thermo rows
    rows = []
    for step in sorted(set(g) & set(lmp)):
        gr, lr = g[step], lmp[step]
        rows.append({"step": step, "floor_y": float(gr["floor_y"]), "lammps_floor_y": lr[6],
                     "gf_kinetic": float(gr["kinetic_energy"]), "lmp_kinetic": lr[1] + lr[2],
                     "gf_contacts": int(gr["contacts"]), "lmp_contacts": lr[0] / 2.0,
                     "gf_wall_contacts": int(gr["wall_contacts"]), "lmp_wall_contacts": lr[5],
                     "gf_com_y": com_small(tw, float(gr["potential_energy"]), float(gr["intruder_y"])), "lmp_com_y": lr[3],
                     "gf_intruder_y": float(gr["intruder_y"]), "lmp_intruder_y": lr[4]})
    if len(rows) < steps // TRACE_EVERY:
        die("the traces share %d steps (expected %d)" % (len(rows), steps // TRACE_EVERY + 1))
    return rows


# The lever-arm check: one grain of radius 1 pressed on the moving left wall by a tilted gravity
# (g_x / k_n = the overlap), sliding and rolling down it for LEVER_STEPS steps in both codes.
LEVER_OVERLAPS = (0.0005, 0.03, 0.06)
LEVER_STEPS = 1000


def lever_arm_check(ctx, tw):
    """Rows of (overlap, grainflow's and LAMMPS's y drop, vy and spin after LEVER_STEPS steps)."""
    out = []
    sd = tw.walls["left"]
    for k, delta in enumerate(LEVER_OVERLAPS):
        d = os.path.join(tw.work, "lever%d" % k)
        os.makedirs(d, exist_ok=True)
        m = tw.rho * math.pi
        gx = delta * sd["kn"] / m
        y0 = 100.0
        with open(os.path.join(d, "grain.csv"), "w") as f:
            f.write("id,x,y,vx,vy,omega,radius\n0,%r,%r,0,0,0,1.0\n" % (1.0 - delta, y0))
        toml = os.path.join(d, "grain.toml")
        with open(toml, "w") as f:
            f.write("\n".join([
                "[simulation]", "steps = %d" % LEVER_STEPS, "dt = %r" % tw.dt, "allow_large_dt = true",
                'integrator = "verlet"', "trace_every = %d" % LEVER_STEPS,
                "[particles]", 'file = "grain.csv"', "density = %r" % tw.rho,
                "[material]", "kn = %r" % tw.mat["kn"], "kt = %r" % tw.mat["kt"], "damping = %r" % tw.mat["damping"],
                "friction = %r" % tw.mat["friction"],
                "[walls]", "kn = %r" % sd["kn"], "kt = %r" % sd["kt"], "damping = %r" % sd["damping"],
                "friction = %r" % sd["friction"],
                "[box]", "width = %r" % tw.width, "height = 1000.0", "top = false",
                "[shaking]", "amplitude = %r" % tw.amp, "period = %r" % tw.period, "start_phase = 0.75",
                "[gravity]", "vector = [%r, -1.0]" % -gx, "[neighbours]", "skin = %r" % tw.skin,
                "[output]", "vtk = false", "checkpoint_every = 0", ""]))
        run = os.path.join(d, "grainflow")
        cmd = [ctx.grainflow, "run", toml, "--out", run, "--overwrite", "--quiet"]
        rc, _, _, _ = run_timed(cmd, 1, ctx.pin, os.path.join(d, "grainflow.log"))
        if rc != 0:
            die("grainflow failed on the lever-arm check:\n%s" % tail(os.path.join(d, "grainflow.log")))
        g = read_bed(os.path.join(run, "final_state.csv"))[0]
        data = os.path.join(d, "grain.data")
        write_data(data, [(0, 1.0 - delta, y0, 0.0, 0.0, 0.0, 1.0)], tw.rho, tw.width, -5.0, 1000.0, INTRUDER)
        screen = os.path.join(d, "lammps.txt")
        cmd = [shutil.which("lmp"), "-in", tw.inp(), "-log", "none", "-screen", screen]
        v = dict(tw.variables, data=data, every=str(LEVER_STEPS), steps=str(LEVER_STEPS), g=repr(math.hypot(gx, 1.0)),
                 gx=repr(-gx), gy="-1.0")
        for key, val in v.items():
            cmd += ["-var", key, val]
        rc, _, _, _ = run_timed(cmd, 1, ctx.pin, os.path.join(d, "lammps.log"), {"OMP_NUM_THREADS": "1"})
        with open(screen) as f:
            last = f.read().split("Loop time", 1)[0].strip().splitlines()[-1].split()
        if rc != 0 or int(last[0]) != LEVER_STEPS:
            die("LAMMPS failed on the lever-arm check (%s)" % screen)
        ke_l, y_l = float(last[2]) + float(last[3]), float(last[4])
        ke_g = 0.5 * m * (g[3] ** 2 + g[4] ** 2) + 0.25 * m * g[5] ** 2
        out.append({"overlap": delta, "gf_drop": y0 - g[2], "lmp_drop": y0 - y_l, "gf_kinetic": ke_g, "lmp_kinetic": ke_l,
                    "gf_spin": g[5]})
    return out


def rel(a, b):
    return (a - b) / b if b else float("nan")


def compare(tw, rows):
    """The step-by-step window and the second-cycle means; (early, cycle, verdicts)."""
    worst = {}
    for tag, first in (("", 0), ("_from100", 99)):
        early = [r for r in rows if first < r["step"] <= EARLY_STEPS]
        for k in ("kinetic", "contacts", "wall_contacts", "com_y"):
            d = [(abs(rel(r["lmp_" + k], r["gf_" + k])), r["step"]) for r in early if r["gf_" + k]]
            worst[k + tag] = max(d) if d else (float("nan"), 0)
    lo, hi = tw.period_steps, 2 * tw.period_steps
    cyc = [r for r in rows if lo <= r["step"] <= hi]
    means = {}
    if cyc:
        for k in ("kinetic", "contacts", "wall_contacts"):
            means[k] = (statistics.fmean(r["gf_" + k] for r in cyc), statistics.fmean(r["lmp_" + k] for r in cyc))
        means["com_height"] = (statistics.fmean(r["gf_com_y"] - r["floor_y"] for r in cyc),
                               statistics.fmean(r["lmp_com_y"] - r["floor_y"] for r in cyc))
        means["com_y"] = (statistics.fmean(r["gf_com_y"] for r in cyc), statistics.fmean(r["lmp_com_y"] for r in cyc))
        means["intruder_height"] = (statistics.fmean(r["gf_intruder_y"] - r["floor_y"] for r in cyc),
                                    statistics.fmean(r["lmp_intruder_y"] - r["floor_y"] for r in cyc))
    verdict = {"early_kinetic": worst["kinetic"][0] <= EARLY_TOL, "early_contacts": worst["contacts"][0] <= EARLY_TOL}
    for k in ("kinetic", "contacts", "com_height"):
        if k in means:
            verdict["cycle_" + k] = abs(rel(means[k][1], means[k][0])) <= CYCLE_TOL
    return worst, means, cyc, verdict


# The ensemble of starts (--ensemble K): after ~1000 steps the two codes' trajectories are chaotic,
# so one start's second-cycle means are one realisation each; K pours (particles.seed = 1..K),
# each settled and then shaken in both codes, give the spread of those means and the standard
# error of their mean difference.
ENSEMBLE_QUANTITIES = (("kinetic", "kinetic energy"), ("contacts", "grain-grain contacts"),
                       ("com_height", "grains' COM above the floor"), ("intruder_height", "intruder above the floor"))


def ensemble(ctx, work, k, steps, matched=False):
    """Per start: (seed, worst, means) of a twin validated from that seed's settled bed (with
    matched, grainflow with LAMMPS's conventions, MATCHED[0])."""
    out = []
    for seed in range(1, k + 1):
        tw = Twin(ctx, os.path.join(work, "ensemble-seed%d" % seed), seed=seed)
        if matched:
            tw = matched_twin(ctx, tw, os.path.join(work, "ensemble-seed%d-matched" % seed), MATCHED[0][1])
        rows = validate(ctx, tw, steps)
        worst, means, _, _ = compare(tw, rows)
        log("bench: shaken ensemble%s seed %d: cycle KE %+.2f %%, contacts %+.2f %%, COM height %+.2f %%" % (
            " (matched)" if matched else "", seed, 100 * rel(means["kinetic"][1], means["kinetic"][0]),
            100 * rel(means["contacts"][1], means["contacts"][0]),
            100 * rel(means["com_height"][1], means["com_height"][0])))
        out.append((seed, worst, means))
    return out


def ensemble_summary(members):
    """Per quantity: the codes' ensemble means, the mean relative difference and its standard
    error over the starts, and the verdict (|mean difference| within CYCLE_TOL)."""
    res = {}
    k = len(members)
    for q, _ in ENSEMBLE_QUANTITIES:
        g = [m[2][q][0] for m in members]
        l = [m[2][q][1] for m in members]
        d = [rel(b, a) for a, b in zip(g, l)]
        se = statistics.stdev(d) / math.sqrt(k) if k > 1 else float("nan")
        res[q] = {"gf": statistics.fmean(g), "lmp": statistics.fmean(l), "gf_sd": statistics.stdev(g) if k > 1 else 0.0,
                  "lmp_sd": statistics.stdev(l) if k > 1 else 0.0, "diff": statistics.fmean(d), "se": se,
                  "agrees": abs(statistics.fmean(d)) <= CYCLE_TOL}
    return res


def ensemble_lines(members, steps, period_steps, matched=False):
    md = ["## Ensemble of starts%s: %d pours, each settled and shaken %d steps in both codes" % (
        ", grainflow with LAMMPS's conventions" if matched else "", len(members), steps), ""]
    md.append("The sample's pour with particles.seed = 1..%d instead of 42, each settled 8000 steps with the box at rest "
              "and written as both codes' start, then validated as above%s. Per start, the relative difference "
              "(LAMMPS - grainflow) / grainflow of the second cycle's means (steps %d..%d), and the largest "
              "kinetic-energy and contact differences at the traced steps in (100, %d]:" % (
                  len(members), " (grainflow with `%s`)" % " ".join(matched_names()) if matched else "", period_steps,
                  2 * period_steps, EARLY_STEPS))
    md.append("")
    md.append("| seed | " + " | ".join(n for _, n in ENSEMBLE_QUANTITIES) + " | early KE (worst) | early contacts (worst) |")
    md.append("|---:|" + "---:|" * (len(ENSEMBLE_QUANTITIES) + 2))
    for seed, worst, means in members:
        md.append("| %d | " % seed + " | ".join("%+.2f %%" % (100 * rel(means[q][1], means[q][0]))
                                                 for q, _ in ENSEMBLE_QUANTITIES) +
                  " | %.2f %% (step %d) | %.2f %% (step %d) |" % (
                      100 * worst["kinetic_from100"][0], worst["kinetic_from100"][1],
                      100 * worst["contacts_from100"][0], worst["contacts_from100"][1]))
    md.append("")
    summ = ensemble_summary(members)
    md.append("| quantity | grainflow mean (sd) | LAMMPS mean (sd) | mean difference +- standard error | tolerance |")
    md.append("|---|---:|---:|---:|---|")
    for q, name in ENSEMBLE_QUANTITIES:
        r = summ[q]
        tol = "%g %%: %s" % (100 * CYCLE_TOL, "agrees" if r["agrees"] else "**disagrees**") if q != "intruder_height" else ""
        md.append("| %s | %.6g (%.3g) | %.6g (%.3g) | %+.2f %% +- %.2f %% | %s |" % (
            name, r["gf"], r["gf_sd"], r["lmp"], r["lmp_sd"], 100 * r["diff"], 100 * r["se"], tol))
    md.append("")
    md.append("A difference larger than about twice its standard error is a systematic one (the codes' models differ: "
              "see the last section), a smaller one is within the start-to-start scatter." if not matched else
              "With the models matched every difference is the chaotic divergence of two codes' roundings after about "
              "1000 steps: it should be within the start-to-start scatter.")
    md.append("")
    return md, summ


def model_differences(tw):
    d = ["lever arms: grainflow's torque arm and the contact point's velocity use r_i - delta/2 from each centre (the middle "
         "of the overlap; r - delta for a wall), LAMMPS's the full radii, so the tangential slip velocity and the torques "
         "differ by the order of delta / r (about 0.06 under 60 rows at k_n = 1000, less higher up); grainflow's "
         "`material.lever_arm = \"radius\"` takes LAMMPS's",
         "wall velocity: grainflow's Verlet takes the walls' velocity at t + dt/2 (with the grains' half-step velocity), "
         "LAMMPS's wiggle at t + dt (the wall's position at t + dt in both): the walls' relative velocity differs by "
         "A omega^2 dt / 2 cos(omega t) <= %.2g (peak wall speed %.3g); along the side walls this is the tangential "
         "slip, so in the first steps, while the walls' speed is a few dt of acceleration, LAMMPS's side walls drag "
         "the bed measurably harder (n + 1 against n + 1/2 steps of acceleration); grainflow's "
         "`shaking.wall_velocity = \"end_of_step\"` takes LAMMPS's" % (
             tw.amp * (2 * math.pi / tw.period) ** 2 * tw.dt / 2, tw.amp * 2 * math.pi / tw.period),
         "normal damping: grainflow 2 zeta sqrt(k_n m_eff) for every pair and wall contact; LAMMPS one gamma_n per unit "
         "effective mass per style, set for two mean grains (pairs) or one mean grain (walls): a grain pair's damping "
         "ratio is zeta sqrt(m_eff / m_eff,mean), within about +-5 %% for radii 1 +- 5 %%; the intruder's pairs have "
         "zeta %.3g in LAMMPS (m_eff of an intruder and a mean grain is %.2f x that of two mean grains: gran/hooke/history "
         "has one gamma_n for all types); the intruder's wall contacts are exact (their own fixes); grainflow's "
         "`damping_per_mass` takes LAMMPS's gamma_n" % (
             tw.intruder_pair_zeta, (tw.intruder_pair_zeta / tw.mat["damping"]) ** 2),
         "tangential history: both Cundall-Strack springs with k_t in force/distance, projected onto the tangent plane, "
         "rescaled on slip; LAMMPS drops a pair's history when it leaves the neighbour list or loses contact, grainflow "
         "on loss of contact",
         "neighbours: both rebuild when a grain moved more than skin/2; grainflow (neighbours.drift = true) measures the "
         "displacements relative to the grains' common drift, LAMMPS from the last build (neighbor %g multi, neigh_modify "
         "delay 0 every 1 check yes); the lists do not change the forces" % tw.skin,
         "contacts: grainflow counts the grain pairs that overlap (active slots), LAMMPS compute contact/atom those closer "
         "than r_i + r_j (halved); the wall contacts of the twin are counted in the input (a grain overlapping the floor "
         "at its position or a side wall)"]
    return d


def timing(ctx, tw, steps, threads):
    """grainflow serial/TBB and LAMMPS MPI, interleaved; plus grainflow with LAMMPS's rebuild rule."""
    jobs = []
    base = []
    for s in tw.sets + TIMING_SETS + ["simulation.trace_every=%d" % steps]:
        base += ["--set", s]
    for t in threads:
        backend = "serial" if t == 1 else "tbb"
        jobs.append(("grainflow", t, Job("shaken-%s-t%d" % (backend, t), len(tw.bed), backend=backend, threads=t,
                                          steps=steps, config=SAMPLE, extra=base)))
        if t == 1:
            jobs.append(("grainflow drift=false", t, Job("shaken-serial-t1-nodrift", len(tw.bed), threads=1, steps=steps,
                                                         config=SAMPLE, extra=base + ["--set", "neighbours.drift=false"])))
        if t > 1 and has_mpi(ctx.grainflow):  # grainflow's MPI backend, t ranks (issue 19)
            jobs.append(("grainflow MPI", t, MpiJob("shaken-mpi-np%d" % t, len(tw.bed), t, steps=steps, config=SAMPLE,
                                                    extra=base)))
        jobs.append(("LAMMPS", t, LammpsJob(len(tw.bed), t, steps, tw.inp(), dict(tw.variables, every=str(steps)),
                                            tag="shaken")))
    measure(ctx, [j for _, _, j in jobs])
    return jobs


def cmd_shaken(ctx):
    a = ctx.args
    steps = a.steps or 5000
    threads = int_list(a.threads or "1,2")
    lmp, lver = lammps_info()
    if not lmp:
        die("no `lmp` (apt-get install -y lammps)")
    ctx.info["lammps"] = lver
    work = os.path.join(ctx.work, "shaken")
    os.makedirs(work, exist_ok=True)
    tw = Twin(ctx, work)
    ctx.info["step_note"] = ("integrator: velocity Verlet (the sample's) at its step dt = %.6g = t_c/%g in both codes"
                             % (tw.dt, tw.settle_summary["collision_time"] / tw.dt))
    log("bench: shaken twin: dt %.6g, A %.6g, period %.6g (%d steps), skin %g, %d grains + intruder (m %.4g, mean grain %.4g)"
        % (tw.dt, tw.amp, tw.period, tw.period_steps, tw.skin, len(tw.bed) - 1, tw.m_intruder, tw.m_mean))
    rows = validate(ctx, tw, steps)
    worst, means, cyc, verdict = compare(tw, rows)
    matched = []
    for k, (label, parts) in enumerate(MATCHED):
        mt = matched_twin(ctx, tw, os.path.join(work, "matched%d" % k), parts)
        mrows = validate(ctx, mt, steps if k == 0 else min(steps, EARLY_STEPS))
        matched.append((label, parts, mt, mrows, compare(mt, mrows)))
    diagnosis = []
    if a.diagnose:
        for k, (label, sets) in enumerate(VARIANTS):
            vt = Twin(ctx, os.path.join(work, "variant%d" % k), sets, bed_from=tw)
            vrows = validate(ctx, vt, min(steps, EARLY_STEPS))
            diagnosis.append((label, sets, compare(vt, vrows)[0], vrows))
        lever = lever_arm_check(ctx, tw)
    else:
        lever = []
    members = ensemble(ctx, work, a.ensemble, steps) if a.ensemble else []
    matched_members = ensemble(ctx, work, a.ensemble, steps, matched=True) if a.ensemble else []
    jobs = [] if a.no_timing else timing(ctx, tw, steps, threads)
    summ = write_report(ctx, tw, steps, rows, worst, means, cyc, verdict, jobs, diagnosis, lever, members, matched,
                        matched_members)
    # The validation's numbers for scripts (tests/bench/test_shaken_twin.py): the largest early
    # differences (relative, and the step) of the sample's model and of each matched variant.
    pick = lambda w: {k: list(w[k]) for k in ("kinetic", "contacts", "com_y")}
    with open(os.path.join(ctx.out, "shaken_twin_validation.json"), "w") as f:
        json.dump({"early_steps": min(steps, EARLY_STEPS), "sample": pick(worst),
                   "matched": {"+".join(parts): pick(res[0]) for _, parts, _, _, res in matched}}, f, indent=1)
    for k, v in matched[0][4][3].items():
        print("shaken twin, grainflow with LAMMPS's conventions, %s: %s" % (k, "agrees" if v else "DISAGREES"))
    for k, v in verdict.items():
        print("shaken twin, the sample's model, %s: %s" % (k, "agrees" if v else "DISAGREES"))
    for q, _ in ENSEMBLE_QUANTITIES[:3]:
        if summ:
            r = summ[q]
            print("shaken twin ensemble cycle_%s: %+.2f %% +- %.2f %% (%s)" % (
                q, 100 * r["diff"], 100 * r["se"], "agrees" if r["agrees"] else "DISAGREES"))
    return verdict


def matched_names():
    return ['material.lever_arm="radius"', 'shaking.wall_velocity="end_of_step"', "material.damping_per_mass",
            "walls.*.damping_per_mass"]


def early_table(rows):
    md = ["| step | floor y | KE grainflow | KE LAMMPS | diff | contacts grainflow | contacts LAMMPS | diff | "
          "wall contacts gf / LAMMPS | grains' COM y gf / LAMMPS |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if r["step"] % TABLE_EVERY or r["step"] > EARLY_STEPS:
            continue
        md.append("| %d | %.4f | %.6g | %.6g | %+.3f %% | %d | %d | %+.3f %% | %d / %d | %.4f / %.4f |" % (
            r["step"], r["floor_y"], r["gf_kinetic"], r["lmp_kinetic"], 100 * rel(r["lmp_kinetic"], r["gf_kinetic"]),
            r["gf_contacts"], r["lmp_contacts"], 100 * rel(r["lmp_contacts"], r["gf_contacts"]), r["gf_wall_contacts"],
            r["lmp_wall_contacts"], r["gf_com_y"], r["lmp_com_y"]))
    md.append("")
    return md


def worst_line(rows, worst):
    return ("Largest difference at the %d traced steps in (0, %d] (every %d steps): kinetic energy %.3f %% (step %d), "
            "contacts %.3f %% (step %d), wall contacts %.3f %% (step %d), grains' centre of mass %.4f %% (step %d)." % (
                len([r for r in rows if 0 < r["step"] <= EARLY_STEPS]), EARLY_STEPS, TRACE_EVERY,
                100 * worst["kinetic"][0], worst["kinetic"][1], 100 * worst["contacts"][0], worst["contacts"][1],
                100 * worst["wall_contacts"][0], worst["wall_contacts"][1], 100 * worst["com_y"][0], worst["com_y"][1]))


def matched_lines(matched, rows, worst):
    label, parts, mt, mrows, (mworst, mmeans, mcyc, mverdict) = matched[0]
    md = ["## The twin validated: grainflow with LAMMPS's conventions", ""]
    md.append("The codes differ in three conventions (last section), each of which grainflow can also take: "
              "`material.lever_arm = \"radius\"` (LAMMPS's torque and slip arms), `shaking.wall_velocity = "
              "\"end_of_step\"` (the wiggled walls' velocity at t + dt) and `damping_per_mass` (LAMMPS's gamma_n per "
              "unit effective mass, for the grains and for each wall; the intruder's wall fixes then take the "
              "grains' value). Run so, on the same settled bed against the same LAMMPS input, grainflow integrates "
              "the equations of the twin, and the stated tolerances are met or not by the twin itself:")
    md.append("")
    md.append("`--set " + " --set ".join(matched_sets(mt, parts)) + "`")
    md.append("")
    md += early_table(mrows)
    md.append(worst_line(mrows, mworst))
    md.append("")
    md.append("Second cycle (one start, after the trajectories diverged: the ensemble below is the comparison): " +
              ", ".join("%s %+.2f %%" % (k.replace("_", " "), 100 * rel(mmeans[k][1], mmeans[k][0]))
                        for k in ("kinetic", "contacts", "com_height") if k in mmeans) + ".")
    md.append("")
    md.append("Verdicts: " + ", ".join("%s %s" % (k.replace("_", " "), "agrees" if ok else "**disagrees**")
                                       for k, ok in mverdict.items()) + ".")
    md.append("")
    md.append("Each convention's share: the largest differences in (0, %d] with grainflow taking LAMMPS's conventions "
              "one at a time (the sample's model is the first row):" % EARLY_STEPS)
    md.append("")
    md.append("| grainflow takes | largest KE diff | KE diff at steps 100 / 300 / 500 / 700 / 900 | largest contacts diff |")
    md.append("|---|---:|---|---:|")
    at = lambda rs: " / ".join("%+.2f %%" % (100 * rel(r["lmp_kinetic"], r["gf_kinetic"]))
                               for r in rs if r["step"] in (100, 300, 500, 700, 900))
    for name, rs, w in [("none (the sample's model)", rows, worst)] + [(m[0], m[3], m[4][0]) for m in matched]:
        md.append("| %s | %.3f %% (step %d) | %s | %.3f %% (step %d) |" % (
            name, 100 * w["kinetic"][0], w["kinetic"][1], at(rs), 100 * w["contacts"][0], w["contacts"][1]))
    md.append("")
    return md


def write_report(ctx, tw, steps, rows, worst, means, cyc, verdict, jobs, diagnosis, lever, members=(), matched=(),
                 matched_members=()):
    fields = ["step", "floor_y", "gf_kinetic", "lmp_kinetic", "gf_contacts", "lmp_contacts", "gf_wall_contacts",
              "lmp_wall_contacts", "gf_com_y", "lmp_com_y", "gf_intruder_y", "lmp_intruder_y"]
    out_rows = [{k: (round(r[k], 6) if isinstance(r[k], float) else r[k]) for k in fields}
                for r in rows if r["step"] % CSV_EVERY == 0]
    write_csv(os.path.join(ctx.out, "shaken_twin.csv"), ctx.info, fields, out_rows)
    v = tw.variables
    md = header_lines(ctx.info, "The shaken Brazil-nut sample against its LAMMPS twin", [
        ("runs", "samples/brazil_nut.toml from its settled bed (8000 settling steps with the box at rest, written as "
                 "final_state.csv with velocities and spins, and as a LAMMPS data file, the intruder as type 2), %d shaken "
                 "steps at dt = %.6g (t_c/10), A = %.6g, period %.6g (%d steps), both codes starting at rest at the bottom "
                 "of the stroke (grainflow start_phase 0.75; LAMMPS wiggle y A period on the floor and both side walls)"
         % (steps, tw.dt, tw.amp, tw.period, tw.period_steps)),
        ("LAMMPS input", "tools/lammps/in.shaken: pair_style gran/hooke/history Kn=%s Kt=%s gamma_n=%.6g gamma_t=0 "
                         "xmu=%s dampflag 0 limit_damping; fix wall/gran hooke/history ... limit_damping yplane 0 NULL / "
                         "xplane 0 %s, wiggle y, gamma_n %.6g (grains) and %.6g (the intruder, its own fixes); "
                         "neighbor %s multi, comm_modify mode multi vel yes, fix nve/sphere disc, fix enforce2d, "
                         "fix gravity 1 (0, -1)" % (v["kn"], v["kt"], float(v["gn"]), v["mu"], v["width"],
                                                    float(v["gnf"]), float(v["gnfi"]), v["skin"])),
        ("walls", "floor k_n %s, k_t %s, mu %s; side walls k_n %s, k_t %s, mu %s (the sample's [walls])" % (
            v["knf"], v["ktf"], v["muf"], v["kns"], v["kts"], v["mus"])),
        ("tolerances (stated before the runs)", "at every traced step in (0, %d] the twin's kinetic energy (translational + "
         "rotational) and grain-grain contacts within %g %% of grainflow's; over the second cycle (steps %d..%d) the "
         "means of the kinetic energy, the contacts and the grains' centre-of-mass height above the floor within %g %%"
         % (EARLY_STEPS, 100 * EARLY_TOL, tw.period_steps, 2 * tw.period_steps, 100 * CYCLE_TOL)),
    ])
    if matched:
        md += matched_lines(matched, rows, worst)
    md.append("## The sample's own model against the twin, before the trajectories go chaotic: every %d steps"
              % TABLE_EVERY)
    md.append("")
    md += early_table(rows)
    md.append(worst_line(rows, worst))
    md.append("")
    md.append("From step 100 on (the bed's kinetic energy above 190, out of the first steps' transient): kinetic energy "
              "%.3f %% (step %d), contacts %.3f %% (step %d)." % (
                  100 * worst["kinetic_from100"][0], worst["kinetic_from100"][1], 100 * worst["contacts_from100"][0],
                  worst["contacts_from100"][1]))
    md.append("")
    md.append("## The sample's own model, second cycle: means over steps %d..%d (%d traced steps)" % (
        tw.period_steps, 2 * tw.period_steps, len(cyc)))
    md.append("")
    md.append("| quantity | grainflow | LAMMPS | diff | tolerance |")
    md.append("|---|---:|---:|---:|---|")
    names = {"kinetic": "kinetic energy", "contacts": "grain-grain contacts", "wall_contacts": "wall contacts",
             "com_height": "grains' COM above the floor", "com_y": "grains' COM y (lab)",
             "intruder_height": "intruder above the floor"}
    for k in ("kinetic", "contacts", "com_height", "wall_contacts", "com_y", "intruder_height"):
        if k in means:
            g, l = means[k]
            tol = ""
            if "cycle_" + k in verdict:
                tol = "%g %%: %s" % (100 * CYCLE_TOL, "agrees" if verdict["cycle_" + k] else "**disagrees**")
            md.append("| %s | %.6g | %.6g | %+.2f %% | %s |" % (names[k], g, l, 100 * rel(l, g), tol))
    md.append("")
    md.append("Verdicts of the sample's model (the differences are the conventions above): " +
              ", ".join("%s %s" % (k.replace("_", " "), "agrees" if ok else "**disagrees**") for k, ok in verdict.items()) +
              ".")
    md.append("")
    if diagnosis:
        md.append("## Where the early difference comes from: the same validation with parts of the law off in both codes")
        md.append("")
        md.append("| variant | --set (both codes) | largest KE diff in (0, %d] | KE diff at steps 100 / 300 / 500 / 700 / "
                  "900 | largest contacts diff |" % EARLY_STEPS)
        md.append("|---|---|---:|---|---:|")
        at = lambda rs: " / ".join("%+.2f %%" % (100 * rel(r["lmp_kinetic"], r["gf_kinetic"]))
                                   for r in rs if r["step"] in (100, 300, 500, 700, 900))
        md.append("| as the sample | | %.2f %% (step %d) | %s | %.2f %% |" % (
            100 * worst["kinetic"][0], worst["kinetic"][1], at(rows), 100 * worst["contacts"][0]))
        for label, sets, w, vrows in diagnosis:
            md.append("| %s | %s | %.2f %% (step %d) | %s | %.2f %% |" % (
                label, " ".join("`%s`" % x for x in sets), 100 * w["kinetic"][0], w["kinetic"][1], at(vrows),
                100 * w["contacts"][0]))
        md.append("")
    if lever:
        md.append("The lever arms, one contact at a time: one grain (r = 1) pressed on the moving left wall by a tilted "
                  "gravity (g_x = k_n delta / m, g_y = -1, so that it rests at overlap delta), then sliding and rolling "
                  "down the wall for %d steps of the shaking, in both codes. grainflow's arm is r - delta, LAMMPS's r."
                  % LEVER_STEPS)
        md.append("")
        md.append("| overlap delta / r | y drop grainflow | y drop LAMMPS | diff | KE grainflow | KE LAMMPS | diff |")
        md.append("|---:|---:|---:|---:|---:|---:|---:|")
        for r in lever:
            md.append("| %g | %.5g | %.5g | %+.2f %% | %.5g | %.5g | %+.2f %% |" % (
                r["overlap"], r["gf_drop"], r["lmp_drop"], 100 * rel(r["lmp_drop"], r["gf_drop"]), r["gf_kinetic"],
                r["lmp_kinetic"], 100 * rel(r["lmp_kinetic"], r["gf_kinetic"])))
        md.append("")
    summ = None
    if members:
        lines, summ = ensemble_lines(members, steps, tw.period_steps)
        md += lines
        if matched_members:
            md += ensemble_lines(matched_members, steps, tw.period_steps, matched=True)[0]
        fields = ["seed"] + ["%s_%s" % (q, c) for q, _ in ENSEMBLE_QUANTITIES for c in ("gf", "lmp")]
        write_csv(os.path.join(ctx.out, "shaken_twin_ensemble.csv"), ctx.info, fields,
                  [dict([("seed", seed)] + [("%s_%s" % (q, c), round(m[q][i], 6)) for q, _ in ENSEMBLE_QUANTITIES
                                            for i, c in enumerate(("gf", "lmp"))]) for seed, _, m in members])
    if jobs:
        md += timing_table(ctx, steps, jobs)
    md.append("## Remaining model differences")
    md.append("")
    for d in model_differences(tw):
        md.append("- " + d)
    md.append("")
    write_md(os.path.join(ctx.out, "shaken_twin.md"), md)
    return summ


def timing_table(ctx, steps, jobs):
    rows = []
    base = {}
    for code, t, j in jobs:
        s = j.summary()
        if not s:
            continue
        key = code.split()[0]
        if t == 1 and code in ("grainflow", "LAMMPS"):
            base[key] = s["wall"]
        row = {"code": code, "workers": t, "steps": steps, "wall_s": round(s["wall"], 4),
               "wall_min_s": round(min(r["wall"] for r in j.results), 4),
               "wall_max_s": round(max(r["wall"] for r in j.results), 4), "rebuilds": s["rebuilds"],
               "repeats": s["repeats"]}
        if code.startswith("grainflow"):
            row.update({k: round(s[k], 4) for k in ("predict", "neighbours", "forces", "correct")})
            row["ms_per_rebuild"] = round(1000 * s["neighbours"] / max(s["rebuilds"], 1), 4)
        else:
            row.update({"lammps_pair_s": round(s["pair"], 4), "lammps_neigh_s": round(s["neigh"], 4),
                        "lammps_comm_s": round(s["comm"], 4), "lammps_modify_s": round(s["modify"], 4)})
            row["ms_per_rebuild"] = round(1000 * s["neigh"] / max(s["rebuilds"], 1), 4)
        rows.append(row)
    lm = {r["workers"]: r["wall_s"] for r in rows if r["code"] == "LAMMPS"}
    for r in rows:
        if r["workers"] > 1 and r["code"].split()[0] in base:
            r["speedup"] = round(base[r["code"].split()[0]] / r["wall_s"], 3)
        if not r["code"].startswith("LAMMPS") and r["workers"] in lm:
            r["vs_lammps"] = round(lm[r["workers"]] / r["wall_s"], 3)
    fields = ["code", "workers", "steps", "wall_s", "wall_min_s", "wall_max_s", "speedup", "vs_lammps", "rebuilds",
              "ms_per_rebuild", "predict", "neighbours", "forces", "correct", "lammps_pair_s", "lammps_neigh_s",
              "lammps_comm_s", "lammps_modify_s", "repeats"]
    write_csv(os.path.join(ctx.out, "shaken_twin_timing.csv"), ctx.info, fields, rows)
    md = ["## Timing: %d shaken steps, %d interleaved rounds (median, min..max)" % (steps, ctx.args.repeats), "",
          "Step loop only (grainflow summary.json wall_seconds, LAMMPS Loop time); observers off in both (grainflow "
          "energy_budget = false, one trace row at the end; LAMMPS thermo at the end); 1 worker pinned with taskset to "
          "one CPU, 2 workers = TBB 2 threads / 2 MPI ranks (mpirun --bind-to core). The machine is shared: these "
          "numbers need a quiet rerun.", "",
          "| code | workers | wall s (min..max) | 2-worker speed-up | LAMMPS / grainflow | neighbour builds | ms per build "
          "| grainflow predict / neighbours / forces / correct s; LAMMPS Pair / Neigh / Comm / Modify s |",
          "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        stages = ("%.3f / %.3f / %.3f / %.3f" % (r["predict"], r["neighbours"], r["forces"], r["correct"])
                  if "predict" in r else "%.3f / %.3f / %.3f / %.3f" % (
                      r["lammps_pair_s"], r["lammps_neigh_s"], r["lammps_comm_s"], r["lammps_modify_s"]))
        md.append("| %s | %d | %.3f (%.3f..%.3f) | %s | %s | %d | %.3f | %s |" % (
            r["code"], r["workers"], r["wall_s"], r["wall_min_s"], r["wall_max_s"],
            ("%.2fx" % r["speedup"]) if r.get("speedup") else "", ("%.2fx" % r["vs_lammps"]) if r.get("vs_lammps") else "",
            r["rebuilds"], r["ms_per_rebuild"], stages))
    md.append("")
    md.append("grainflow's rebuild count includes its first build; its neighbours stage is the whole rebuild (cells, "
              "list, history merge, wall candidates) plus the per-step check. LAMMPS's Neigh is its list builds only.")
    md.append("")
    return md
