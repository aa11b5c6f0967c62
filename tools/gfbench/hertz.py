"""`peer --law hertz` (issue 16): grainflow's Hertz-Mindlin law against two LAMMPS twins on a
Hertz-settled bed, with grainflow's linear law on the same bed as the in-code reference. The
Hertz parameters (chosen so that the bed is as stiff as the linear one), the Hertz-settled bed,
the twins' parameters (tools/lammps/in.bed_hertz: gran/hertz/history; in.bed_granular: pair
granular hertz/material + Mindlin + Tsuji, the same physics as grainflow), the validation of the
twins (contacts and kinetic energy every VALIDATE_EVERY steps) and the interleaved timing, in
peer_hertz.csv and peer_hertz.md."""

import csv
import json
import math
import os
import shutil
import statistics
import time

from .beds import bed_toml, make_bed, read_state, settle, write_bed_csv
from .common import HERE, cpus_for, die, fmt, header_lines, int_list, write_csv, write_md
from .grainflow_jobs import Job, measure
from .lammps import LammpsJob, lammps_info, write_lammps_data

# The Hertz material of the benchmark (grain-grain and grain-wall alike).
NU = 0.3                 # Poisson ratio
RESTITUTION = 0.5        # grainflow's default e (the linear bed is critically damped: e ~ 0)
DELTA_REF = 0.02         # overlap at which the Hertz law is as stiff as the linear one: the median
#                          grain-grain overlap of the linear-settled 10^4 bed (0.019)
HERTZ_BED_VERSION = 1    # bump when the Hertz bed recipe changes
RELAX_STEPS = 8000       # Hertz relaxation of the linear-settled bed (Verlet, t_c/10, 2 threads):
#                          it does not reach the linear bed's 1e-3 m g r per grain (grains deep in
#                          the bed keep spinning in sliding contacts), so a fixed length, and the
#                          bed restarts at rest from the relaxed positions
VALIDATE_EVERY = 100     # traced steps of the validation runs
CONTACT_TOL = 0.01       # stated tolerances of the validation: contacts (relative),
KE_TOL = 0.10            # kinetic energy (relative, of the larger) at every traced step but 0


def hertz_restitution(c, h=2e-4):
    """The restitution of grainflow's clamped Hertzian dashpot u'' = -max(0, u^1.5 + c u^0.25 u')
    (the RK4 of algorithms/laws/hertz_mindlin.hpp, step for step)."""
    def accel(u, du):
        if u <= 0.0:
            return 0.0
        f = u * math.sqrt(u) + c * math.sqrt(math.sqrt(u)) * du
        return -f if f > 0.0 else 0.0
    u, du = 0.0, 1.0
    for k in range(200000):
        k1u, k1v = du, accel(u, du)
        k2u, k2v = du + 0.5 * h * k1v, accel(u + 0.5 * h * k1u, du + 0.5 * h * k1v)
        k3u, k3v = du + 0.5 * h * k2v, accel(u + 0.5 * h * k2u, du + 0.5 * h * k2v)
        k4u, k4v = du + h * k3v, accel(u + h * k3u, du + h * k3v)
        un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
        dn = du + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if un <= 0.0 and k > 0:
            s = u / (u - un)
            return -(du + s * (dn - du))
        u, du = un, dn
    return 0.0


def hertz_damping(e):
    """grainflow's damping constant c of restitution e (HertzMindlin::prepare's bisection)."""
    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while hertz_restitution(hi) > e and hi < 1e3:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if hertz_restitution(mid) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def tsuji_alpha(e):
    """LAMMPS `damping tsuji`: the damping constant it makes of a restitution e (Tsuji's fit)."""
    return 1.2728 - 4.2783 * e + 11.087 * e ** 2 - 22.348 * e ** 3 + 27.467 * e ** 4 - 18.022 * e ** 5 + 4.8218 * e ** 6


def tsuji_restitution(c):
    """The restitution to give LAMMPS's `damping tsuji` so that its alpha(e) is c (bisection; alpha
    decreases from 1.2728 at e = 0 to 0 at e = 1)."""
    if not 0.0 < c < tsuji_alpha(0.0):
        die("damping constant %g is outside LAMMPS's Tsuji range (0, %g)" % (c, tsuji_alpha(0.0)))
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if tsuji_alpha(mid) > c:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class HertzParams:
    """The Hertz material: E from the linear k_n (secant stiffness (4/3) E* sqrt(R* delta) = k_n at
    delta = DELTA_REF for two grains of the mean radius), impact_speed from the lightest pair (its
    Hertz contact time = the linear law's, so the default dt_fraction gives the same dt)."""

    def __init__(self, eng, r_min):
        self.nu, self.e, self.mu, self.mu_wall = NU, RESTITUTION, eng.friction, eng.wall_friction
        r_pair = 0.5 * eng.radius
        self.e_star = 0.75 * eng.kn / math.sqrt(r_pair * DELTA_REF)
        self.E = self.e_star * 2.0 * (1.0 - NU * NU)
        self.g_star = self.E / (4.0 * (2.0 - NU) * (1.0 + NU))
        m_min = eng.density * math.pi * r_min ** 2
        t_lin = math.pi / math.sqrt(eng.kn / (0.5 * m_min))
        # t = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (hertz_mindlin.hpp) solved for v
        self.impact_speed = (0.5 * m_min) ** 2 / (0.5 * r_min * self.e_star ** 2 * (t_lin / 2.868) ** 5)
        self.t_c = t_lin
        self.c = hertz_damping(self.e)

    def toml_lines(self):
        keys = ["law = \"hertz\"", "youngs_modulus = %r" % self.E, "poisson = %r" % self.nu, "restitution = %r" % self.e,
                "impact_speed = %r" % self.impact_speed]
        return ["[material]"] + keys + ["friction = %r" % self.mu, "[walls]"] + keys[1:] + ["friction = %r" % self.mu_wall]

    def describe(self):
        return ("E = %.6g, nu = %g (E* = %.6g, G* = %.6g), restitution %g (grainflow's damping constant c = %.6f), "
                "impact_speed %.6g, friction %g (walls %g)" % (self.E, self.nu, self.e_star, self.g_star, self.e, self.c,
                                                                self.impact_speed, self.mu, self.mu_wall))


def make_hertz_bed(ctx, n, hp):
    """The bed of n grains relaxed with the Hertz law from the linear-settled bed (cached): the
    positions after RELAX_STEPS steps, at rest."""
    lin = make_bed(ctx, n)
    key = "hertz-bed-v%d-n%d-E%.6g-e%g" % (HERTZ_BED_VERSION, n, hp.E, hp.e)
    d = os.path.join(ctx.cache, key)
    meta_path = os.path.join(d, "bed.json")
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            return json.load(f)
    os.makedirs(d, exist_ok=True)
    t0 = time.time()
    text = bed_toml(ctx.eng, lin["width"], lin["height"], file=lin["csv"], integrator="verlet", trace_every=1000,
                    checkpoint_every=RELAX_STEPS, material=hp.toml_lines())
    run, ke, done, per_tc = settle(ctx, os.path.join(d, "settle"), text, n, RELAX_STEPS, RELAX_STEPS,
                                   min(2, len(cpus_for(64))))
    grains = read_state(os.path.join(run, "final_state.csv"))
    with open(os.path.join(run, "final_state.csv")) as f:
        rows = list(csv.DictReader(f))
    m = [ctx.eng.density * math.pi * float(r["radius"]) ** 2 for r in rows]
    ke_t = sum(0.5 * mi * (float(r["vx"]) ** 2 + float(r["vy"]) ** 2) for mi, r in zip(m, rows)) / n
    path = os.path.join(d, "bed.csv")
    write_bed_csv(path, grains)
    meta = dict(lin, csv=path, kinetic_per_grain_at_end=ke, translational_per_grain_at_end=ke_t,
                seconds=round(time.time() - t0, 1),
                method="%s; then relaxed %d Verlet steps at t_c/%g with the Hertz law (from rest; kinetic energy per grain "
                       "at the end %.2e m g r, of which translational %.2e: the rest is spin), restarted at rest from the "
                       "relaxed positions" % (lin["method"], done, per_tc, ke, ke_t))
    with open(meta_path, "w") as f:
        json.dump(meta, f, indent=1)
    shutil.rmtree(os.path.join(d, "settle"), ignore_errors=True)
    return meta


def twin_variables(ctx, bed, hp, dt, steps):
    """-var variables of tools/lammps/in.bed_hertz and in.bed_granular, and the conversions."""
    eng = ctx.eng
    data = os.path.join(ctx.cache, "lammps", "hertz-bed-v%d-n%d-E%.6g-e%g.data" % (HERTZ_BED_VERSION, bed["grains"], hp.E, hp.e))
    os.makedirs(os.path.dirname(data), exist_ok=True)
    grains = write_lammps_data(eng, bed, data)
    r_mean = sum(r for _, _, r in grains) / len(grains)
    m_mean = eng.density * math.pi * sum(r * r for _, _, r in grains) / len(grains)
    kn, kt = 4.0 / 3.0 * hp.e_star, 8.0 * hp.g_star

    def gammas(m_eff, r_eff):
        # grainflow: c sqrt(K m*) delta^(1/4), K = kn sqrt(R*); LAMMPS: sqrt(R* delta) m* gamma;
        # equal at delta = DELTA_REF (the tangential one with 8 G* sqrt(R*) for K)
        g = lambda k: hp.c * math.sqrt(k * math.sqrt(r_eff) / m_eff) * DELTA_REF ** -0.25 / math.sqrt(r_eff)
        return g(kn), g(kt)
    gn, gt = gammas(0.5 * m_mean, 0.5 * r_mean)
    gnw, gtw = gammas(m_mean, r_mean)
    common = {"data": data, "rho": repr(eng.density), "mu": repr(hp.mu), "muw": repr(hp.mu_wall), "skin": repr(eng.skin),
              "dt": repr(dt), "width": repr(bed["width"]), "steps": str(steps), "every": str(steps)}
    history = dict(common, kn=repr(kn), kt=repr(kt), gn=repr(gn), gt=repr(gt), gnw=repr(gnw), gtw=repr(gtw))
    e_lammps = tsuji_restitution(hp.c)
    granular = dict(common, E=repr(hp.E), nu=repr(hp.nu), Ew=repr(hp.E / (1.0 + hp.nu)), e=repr(e_lammps), kt=repr(kt),
                    xg=repr(math.sqrt(kt / kn)))
    conv = {"kn": kn, "kt": kt, "gn": gn, "gt": gt, "gnw": gnw, "gtw": gtw, "e_lammps": e_lammps, "xg": math.sqrt(kt / kn),
            "Ew": hp.E / (1.0 + hp.nu), "m_mean": m_mean, "r_mean": r_mean}
    return history, granular, conv


TWINS = (("gran-hertz-history", "in.bed_hertz"), ("granular", "in.bed_granular"))


def rel(a, b):
    m = max(abs(a), abs(b))
    return abs(a - b) / m if m > 0 else 0.0


def validate(ctx, n, cfg, history, granular, steps):
    """One untimed run each of grainflow Hertz (serial) and both twins (1 rank) traced every
    VALIDATE_EVERY steps: rows of (step, gf contacts, gf KE, {twin: (contacts, KE)})."""
    every = VALIDATE_EVERY
    gf = Job("validate-n%d-hertz" % n, n, config=cfg, steps=steps, extra=["--set", "simulation.trace_every=%d" % every])
    r = gf.run(ctx, keep=False)
    if not r:
        die("grainflow (Hertz) failed on the validation run")
    trace = {s: (c, k) for s, c, k in r["trace"]}
    twins = {}
    for (tag, inp), v in zip(TWINS, (history, granular)):
        lj = LammpsJob(n, 1, steps, os.path.join(HERE, "lammps", inp), dict(v, every=str(every)), tag="validate-" + tag)
        lr = lj.run(ctx, keep=False)
        if not lr:
            die("LAMMPS twin %s failed on the validation run" % tag)
        twins[tag] = {s: (c, k) for s, c, k in lr["thermo"]}
    rows = []
    for s in sorted(trace):
        if all(s in t for t in twins.values()):
            rows.append((s, trace[s][0], trace[s][1], {tag: twins[tag][s] for tag, _ in TWINS}))
    return rows


def cmd_peer_hertz(ctx):
    a = ctx.args
    eng = ctx.eng
    grains = int_list(a.grains)
    threads = int_list(a.threads)
    steps = a.steps
    lmp, lver = lammps_info()
    if not lmp:
        die("no `lmp` (apt-get install -y lammps): peer --law hertz needs LAMMPS")
    ctx.info["lammps"] = lver
    rows, vrows, params = [], [], {}
    for n in grains:
        lin_bed = make_bed(ctx, n)
        hp = HertzParams(eng, min(r for _, _, r in read_state(lin_bed["csv"])))
        bed = make_hertz_bed(ctx, n, hp)
        d = os.path.join(ctx.cache, "configs")
        os.makedirs(d, exist_ok=True)
        cfgs = {}
        for law, material in (("linear", None), ("hertz", hp.toml_lines())):
            cfgs[law] = os.path.join(d, "bench-hertz-bed-n%d-%s%s.toml" % (n, law, "-" + a.integrator if a.integrator else ""))
            with open(cfgs[law], "w") as f:
                text = bed_toml(eng, bed["width"], bed["height"], file=bed["csv"], steps=steps, material=material,
                                integrator=a.integrator).replace("[output]", "[output]\nfinal_state = false")
                if a.integrator and a.integrator != eng.integrator:  # the default integrator's step
                    text = text.replace("[simulation]\n", "[simulation]\ndt_fraction = %r\n" % eng.dt_fraction, 1)
                f.write(text)
        gf = {}
        for law in ("linear", "hertz"):
            for t in threads:
                backend = "serial" if t == 1 else a.peer_backend
                gf[law, t] = Job("gf-%s-n%d-%s-t%d" % (law, n, backend, t), n, backend=backend, threads=t,
                                 variant=(a.peer_partitioner if backend == "tbb" else None), steps=steps, config=cfgs[law])
        probe_h = gf["hertz", 1].run(ctx, steps=1, keep=False)
        probe_l = gf["linear", 1].run(ctx, steps=1, keep=False)
        if not probe_h or not probe_l:
            die("grainflow failed on the Hertz bed")
        if rel(probe_h["dt"], probe_l["dt"]) > 1e-9:
            die("the Hertz and linear steps differ: %r vs %r" % (probe_h["dt"], probe_l["dt"]))
        dt = probe_h["dt"]
        history, granular, conv = twin_variables(ctx, bed, hp, dt, steps)
        params[n] = (hp, bed, conv, dt)
        if not a.no_validate:
            for s, gc, gk, tw in validate(ctx, n, cfgs["hertz"], history, granular, steps):
                vrows.append({"grains": n, "step": s, "gf_contacts": int(gc), "gf_kinetic": gk,
                              "history_contacts": tw["gran-hertz-history"][0], "history_kinetic": tw["gran-hertz-history"][1],
                              "granular_contacts": tw["granular"][0], "granular_kinetic": tw["granular"][1]})
        lm = {}
        for tag, inp in TWINS:
            for t in threads:
                lm[tag, t] = LammpsJob(n, t, steps, os.path.join(HERE, "lammps", inp),
                                       history if tag == "gran-hertz-history" else granular, tag="lammps-" + tag)
        # One round: gf linear, gf Hertz, then each twin, at each thread/rank count.
        jobs = [gf["linear", t] for t in threads] + [gf["hertz", t] for t in threads] + [lm[k, t] for k, _ in TWINS for t in threads]
        for t in threads:
            for law in ("linear", "hertz"):
                gf[law, t].measure_setup(ctx)
        measure(ctx, jobs)
        for t in threads:
            lin, hz = gf["linear", t].summary(), gf["hertz", t].summary()
            for label, job, s in [("grainflow linear", gf["linear", t], lin), ("grainflow hertz", gf["hertz", t], hz)] + [
                    ("LAMMPS " + k, lm[k, t], lm[k, t].summary()) for k, _ in TWINS]:
                if not s:
                    continue
                if isinstance(job, LammpsJob) and job.results[-1].get("thermo"):
                    s["kinetic"] = job.results[-1]["thermo"][-1][2]  # with the rotational energy, as grainflow's
                row = {"grains": n, "threads": t, "steps": steps, "code": label, "dt": dt, "wall_s": round(s["wall"], 5),
                       "pps": round(s["pps"]), "pps_min": round(s["pps_min"]), "pps_max": round(s["pps_max"]),
                       "rebuilds": s["rebuilds"], "contacts": s["contacts"], "kinetic": s["kinetic"], "repeats": s["repeats"],
                       "pps_cpu": round(s["pps_cpu"]) if s.get("pps_cpu") else ""}
                if hz and label != "grainflow hertz":
                    row["hertz_over"] = round(hz["pps"] / s["pps"], 4)
                    row["hertz_over_rounds"] = round(round_ratio(gf["hertz", t], job), 4)
                rows.append(row)
    fields = ["grains", "threads", "steps", "code", "dt", "wall_s", "pps", "pps_min", "pps_max", "pps_cpu", "rebuilds",
              "contacts", "kinetic", "hertz_over", "hertz_over_rounds", "repeats"]
    write_csv(os.path.join(ctx.out, "peer_hertz.csv"), ctx.info, fields, rows)
    if vrows:
        write_csv(os.path.join(ctx.out, "peer_hertz_validation.csv"), ctx.info,
                  ["grains", "step", "gf_contacts", "gf_kinetic", "history_contacts", "history_kinetic", "granular_contacts",
                   "granular_kinetic"], vrows)
    write_report(ctx, rows, vrows, params)
    for r in rows:
        print("peer hertz N=%d, %d thread(s)/rank(s): %-32s %s particle-steps/s [%s..%s]%s" % (
            r["grains"], r["threads"], r["code"], fmt(float(r["pps"])), fmt(float(r["pps_min"])), fmt(float(r["pps_max"])),
            "; grainflow hertz / this = %.3f (median of per-round ratios %.3f)" % (r["hertz_over"], r["hertz_over_rounds"])
            if r.get("hertz_over") else ""))
    return rows


def round_ratio(num, den):
    """The median over the interleaved rounds of num's rate / den's rate in the same round."""
    pairs = list(zip(num.results, den.results))
    return statistics.median(a["pps"] / b["pps"] for a, b in pairs) if pairs else float("nan")


def verdict(x, lo):
    return "met" if x >= lo else "not met"


def write_report(ctx, rows, vrows, params):
    a = ctx.args
    eng = ctx.eng
    extra = [("command", "`tools/bench.py peer --law hertz --grains %s --threads %s --steps %d --repeats %d%s --out %s`" % (
        a.grains, a.threads, a.steps, a.repeats, " --integrator " + a.integrator if a.integrator else "", a.out)),
        ("runs", "per grain count one round = grainflow linear and Hertz at each thread count, then LAMMPS "
                 "gran/hertz/history and LAMMPS granular at each rank count; %d round(s) after %d warm-up run(s) each; "
                 "medians. grainflow: cells, serial at 1 thread, --backend %s (partitioner %s) above; LAMMPS: MPI ranks = "
                 "threads (`mpirun --allow-run-as-root -np N --bind-to core`); 1-thread runs pinned with taskset"
         % (a.repeats, a.warmup, a.peer_backend, a.peer_partitioner)),
        ("step", ctx.info["step_note"])]
    md = header_lines(ctx.info, "grainflow Hertz-Mindlin vs LAMMPS (gran/hertz/history and granular) and grainflow linear", extra)
    md += ["## The beds and the Hertz material", ""]
    for n, (hp, bed, conv, dt) in sorted(params.items()):
        md.append("- **%s grains**: %s; dt = %r (Hertz and linear "
                  "alike, t_c = %.6g); Hertz material %s" % (format(n, ","), bed["method"],
                                                             dt, hp.t_c, hp.describe()))
    hp, bed, conv, dt = params[sorted(params)[-1]]
    md += ["",
           "E is chosen so that the Hertz law is as stiff as the linear one at the bed's typical contact: the secant "
           "stiffness (4/3) E* sqrt(R* delta) equals k_n = %g at delta = %g (the median grain-grain overlap of the "
           "linear-settled 10^4 bed is 0.019) for R* = r/2; impact_speed makes the Hertz contact time of the lightest "
           "pair equal to the linear law's pi / sqrt(k_n / m*), so both laws take the same dt (checked: the runs' dt agree "
           "to 1e-9). The Hertz runs (and the linear reference) start at rest from the Hertz-relaxed bed above."
           % (eng.kn, DELTA_REF), "",
           "## The LAMMPS twins", "",
           "| | tools/lammps/in.bed_hertz (`pair_style gran/hertz/history`) | tools/lammps/in.bed_granular (`pair_style granular`) |",
           "|---|---|---|",
           "| elastic normal | `kn` = (4/3) E* = %.6g: LAMMPS sqrt(R* delta) kn delta = grainflow's (4/3) E* sqrt(R* delta) delta exactly | "
           "`hertz/material E nu`: (4/3) E/(2 (1 - nu^2)) exactly; walls: fix wall/gran takes (4/3) E/(2 (1 - nu)), so "
           "the walls get E/(1 + nu) = %.6g (a disk resting on the floor then sinks (m g / K)^(2/3) to 1e-7; with E it sinks 16 %% less) |"
           % (conv["kn"], conv["Ew"]),
           "| normal damping | sqrt(R* delta) m* gamma_n v_n (grows like delta^(1/2), grainflow's like delta^(1/4)): "
           "gamma_n = %.6g (pairs, m* = m_mean/2, R* = r_mean/2), %.6g (walls) equal to grainflow's c sqrt(K m*) delta^(1/4) "
           "at delta = %g; harder (softer) above (below) | `damping tsuji` with e = %.6f, whose Tsuji polynomial alpha(e) "
           "is grainflow's c = %.6f (LAMMPS's alpha(%g) would be %.4f: the fit is of the unclamped model): c sqrt(K m*) "
           "delta^(1/4) exactly, per pair |" % (conv["gn"], conv["gnw"], DELTA_REF, conv["e_lammps"], hp.c, hp.e, tsuji_alpha(hp.e)),
           "| clamp | grain pairs (limit_damping); walls not: fix wall/gran hertz/history accepts `limit_damping` and "
           "ignores it (a damped drop rebounds as the unclamped model) | pairs and walls (`limit_damping`, which works "
           "in this fix style: the drop rebounds as the clamped model to 0.1 %) |",
           "| tangential | kt = 8 G* = %.6g, sqrt(R* delta) (kt s + m* gamma_t v_t), dampflag 1, gamma_t = %.6g (pairs), "
           "%.6g (walls) matched as gamma_n | `tangential mindlin` k_t = 8 G* (x a), damping x_gamma = sqrt(8 G* / ((4/3) "
           "E*)) = %.6f times the normal one = grainflow's c sqrt(8 G* sqrt(R*) m*) delta^(1/4) |"
           % (conv["kt"], conv["gt"], conv["gtw"], conv["xg"]),
           "| both | velocity Verlet (grainflow: Gear) at grainflow's dt; Coulomb cap mu abs(F_n) (grainflow mu max(F_n, 0)); "
           "2D history projected onto the tangent plane (pair granular also rescales it to its old length, grainflow's 2D "
           "does not); rotational energy from `compute erotate/sphere` x 1.25 (it takes I = 0.4 m r^2, a disk's is "
           "0.5 m r^2) | |",
           ""]
    if vrows:
        md += ["## Validation (untimed runs: grainflow Hertz serial, each twin on 1 rank, traced every %d steps)" % VALIDATE_EVERY, "",
               "Tolerances stated before the runs: grain-grain contacts within %g %%, kinetic energy (translational + "
               "rotational) within %g %% of the larger, at every traced step after 0." % (100 * CONTACT_TOL, 100 * KE_TOL), "",
               "| grains | step | contacts gf / history / granular | KE gf / history / granular | contacts rel. diff history, granular | KE rel. diff history, granular |",
               "|---:|---:|---|---|---|---|"]
        worst = {}
        for v in vrows:
            dc = (rel(v["gf_contacts"], v["history_contacts"]), rel(v["gf_contacts"], v["granular_contacts"]))
            dk = (rel(v["gf_kinetic"], v["history_kinetic"]), rel(v["gf_kinetic"], v["granular_kinetic"]))
            if v["step"] > 0:
                w = worst.setdefault(v["grains"], [0.0, 0.0, 0.0, 0.0])
                worst[v["grains"]] = [max(w[0], dc[0]), max(w[1], dc[1]), max(w[2], dk[0]), max(w[3], dk[1])]
            md.append("| %s | %d | %d / %d / %d | %s / %s / %s | %.2e, %.2e | %.2e, %.2e |" % (
                format(v["grains"], ","), v["step"], v["gf_contacts"], v["history_contacts"], v["granular_contacts"],
                fmt(v["gf_kinetic"], 4), fmt(v["history_kinetic"], 4), fmt(v["granular_kinetic"], 4), dc[0], dc[1], dk[0], dk[1]))
        md.append("")
        for n, w in sorted(worst.items()):
            md.append("- %s grains, worst over steps > 0: gran/hertz/history contacts %.2e (%s), KE %.2e (%s); granular "
                      "contacts %.2e (%s), KE %.2e (%s)" % (
                          format(n, ","), w[0], "within" if w[0] <= CONTACT_TOL else "OUTSIDE", w[2],
                          "within" if w[2] <= KE_TOL else "OUTSIDE", w[1], "within" if w[1] <= CONTACT_TOL else "OUTSIDE",
                          w[3], "within" if w[3] <= KE_TOL else "OUTSIDE"))
        md.append("")
    md += ["## Speed", "",
           "| grains | threads/ranks | code | particle-steps/s (min..max) | per loop CPU-s | neighbour builds | contacts / KE after the run | grainflow Hertz / this (ratio of medians; median of per-round ratios) |",
           "|---:|---:|---|---:|---:|---:|---|---|"]
    for r in rows:
        md.append("| %s | %d | %s | %s (%s..%s) | %s | %s | %d / %s | %s |" % (
            format(r["grains"], ","), r["threads"], r["code"], fmt(float(r["pps"])), fmt(float(r["pps_min"])),
            fmt(float(r["pps_max"])), fmt(float(r["pps_cpu"])) if r["pps_cpu"] else "-", r["rebuilds"], int(r["contacts"]),
            fmt(r["kinetic"], 4), ("%.3f; %.3f" % (r["hertz_over"], r["hertz_over_rounds"])) if r.get("hertz_over") else "-"))
    md += ["", "Targets (issue 16): Hertz at most 20 % slower than linear (grainflow Hertz / linear rate >= 0.833), and "
           ">= 1.5x LAMMPS `gran/hertz/history` at 1 thread vs 1 rank and 2 threads vs 2 ranks:", ""]
    for r in rows:
        if not r.get("hertz_over"):
            continue
        lo = 1.0 / 1.2 if r["code"] == "grainflow linear" else 1.5
        md.append("- %s grains, %d thread(s)/rank(s), vs %s: %.3f (per-round median %.3f), target %.3g: %s%s" % (
            format(r["grains"], ","), r["threads"], r["code"], r["hertz_over"], r["hertz_over_rounds"], lo,
            verdict(r["hertz_over_rounds"], lo), " (for reference: the issue names gran/hertz/history)"
            if r["code"] == "LAMMPS granular" else ""))
    md.append("")
    write_md(os.path.join(ctx.out, "peer_hertz.md"), md)
