"""The LAMMPS twin of the benchmark bed: its version check, the damping conversion, the data file
and -var variables for tools/lammps/in.bed, a LAMMPS run read back from its screen output
(LammpsJob), and the model differences that remain."""

import math
import os
import re
import shutil
import statistics

from .beds import POLY, read_state
from .common import HERE, cpus_for, die, log, run_timed, sh, tail
from .grainflow_jobs import finish_run


def model_differences(eng):
    """What still differs between grainflow and its LAMMPS twin."""
    integrator = "Gear predictor-corrector (6 values)" if eng.integrator == "gear" else eng.integrator_name
    critical = "exactly critical" if eng.damping == 1 else "damping ratio %g" % eng.damping
    return [
        "integrator: grainflow %s at dt = t_c/%g; LAMMPS velocity Verlet (fix nve/sphere disc) at the same dt" % (
            integrator, 1.0 / eng.dt_fraction),
        "normal damping: grainflow gamma_n = 2 zeta sqrt(k_n m_eff) per pair (%s for every pair); LAMMPS "
        "takes one gamma_n per unit effective mass, set to 2 zeta sqrt(k_n / m_eff) for two grains of the mean mass, so "
        "a pair's damping ratio is zeta sqrt(m_eff / m_eff,mean) (within about +-%g %% for radii %g +- %g %%)" % (
            critical, 100 * POLY, eng.radius, 100 * POLY),
        "repulsion clamp: grainflow clamps the normal force at 0 for grain-grain and wall contacts; LAMMPS does so for "
        "grain-grain (pair_style keyword limit_damping), but tools/lammps/in.bed gives its fix wall/gran no "
        "limit_damping, so a wall contact pulls at the end of a collision (this version honours the keyword on "
        "fix wall/gran hooke/history: a critically damped disk dropped on the floor leaves with it and sticks without "
        "it; tools/lammps/in.shaken uses it)",
        "Coulomb cap: grainflow mu * max(f_n, 0); LAMMPS mu * |f_n| (the same with the clamp)",
        "tangential history: both Cundall-Strack springs, F_t = -k_t s with k_t in force/distance (LAMMPS's Kt for "
        "gran/hooke/history is not a ratio to Kn and not 2/7 Kn unless NULL), projected onto the tangent plane each step "
        "without rescaling and rescaled on slip to carry the capped force; no tangential viscous damping in either "
        "(LAMMPS gamma_t = 0, dampflag 0). LAMMPS drops a pair's history when it leaves the neighbour list or loses contact; "
        "grainflow zeroes it on loss of contact and carries it across rebuilds by merging the lists",
        "neighbours: both bin/cell searches with skin %g rebuilt when a grain moved more than skin/2 (LAMMPS neighbor "
        "%g bin, neigh_modify delay 0 every 1 check yes); LAMMPS also re-sorts atoms spatially every 1000 steps (atom_modify "
        "sort default), grainflow never reorders" % (eng.skin, eng.skin),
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
    m = re.search(r"(?:LAMMPS|Simulator) - (.*?)\n", out + "\n")  # `lmp -h`: "... Simulator - 29 Sep 2021 - Update 2"
    ver = m.group(1).strip() if m else "?"
    if "GRANULAR" not in out:
        die("this LAMMPS has no GRANULAR package (`lmp -h`)")
    mpi = shutil.which("mpirun")
    return lmp, "%s (%s), GRANULAR package, %s" % (ver, lmp, "OpenMPI mpirun" if mpi else "no mpirun")


def lammps_gamma_n(eng, m_eff):
    """LAMMPS gran/hooke/history: F_n = k_n delta - m_eff gamma_n v_n, so gamma_n per unit mass."""
    return 2.0 * eng.damping * math.sqrt(eng.kn / m_eff)


def mean_mass(eng):
    """The mean grain mass rho pi <r^2> for radii uniform in r (1 +- POLY)."""
    return eng.density * math.pi * eng.radius ** 2 * (1 + POLY ** 2 / 3)


def write_lammps_data(eng, bed, data):
    """The LAMMPS data file of a bed (made once: cached at `data`); returns the bed's grains."""
    n = bed["grains"]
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
                f.write("%d 1 %.17g %.17g %.17g %.17g 0\n" % (i + 1, 2.0 * r, eng.density, x, y))
        os.replace(tmp, data)
    return grains


def write_lammps_input(ctx, bed, steps, dt, ranks):
    """The data file of the bed (cached) and the -var variables of tools/lammps/in.bed; dt is
    grainflow's (its summary.json), the rest the bed's config."""
    eng = ctx.eng
    d = os.path.join(ctx.cache, "lammps")
    os.makedirs(d, exist_ok=True)
    n = bed["grains"]
    data = os.path.join(d, "bed-n%d.data" % n)
    grains = write_lammps_data(eng, bed, data)
    r2 = sum(r * r for _, _, r in grains) / len(grains)
    m_mean = eng.density * math.pi * r2
    g_pair = lammps_gamma_n(eng, 0.5 * m_mean)
    g_wall = lammps_gamma_n(eng, m_mean)
    # tools/lammps/in.bed takes its variables from the command line (-var).
    variables = {"data": data, "rho": repr(eng.density), "kn": repr(eng.kn), "kt": repr(eng.kt), "gn": repr(g_pair),
                 "gnw": repr(g_wall), "mu": repr(eng.friction), "muw": repr(eng.wall_friction), "skin": repr(eng.skin),
                 "dt": repr(dt), "width": repr(bed["width"]), "steps": str(steps)}
    return os.path.join(HERE, "lammps", "in.bed"), variables, {"gamma_n_pair": g_pair, "gamma_n_wall": g_wall, "m_mean": m_mean}


class LammpsJob:
    def __init__(self, n, ranks, steps, inp, variables, tag="lammps"):
        self.n, self.ranks, self.steps, self.inp, self.variables = n, ranks, steps, inp, variables
        self.name = "%s-n%d-np%d" % (tag, n, ranks)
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
        # Every thermo row of `step c_csum c_ke [rotational energy]` (the Hertz twins print the
        # third column): (step, contacts, translational + rotational kinetic energy).
        r["thermo"] = [(int(m3.group(1)), float(m3.group(2)) / 2.0, float(m3.group(3)) + float(m3.group(4) or 0.0))
                       for m3 in re.finditer(r"^\s*(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)(?:[ \t]+([0-9.eE+-]+))?[ \t]*$", text, re.M)]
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

