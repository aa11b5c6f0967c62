"""The `peer` subcommand: grainflow against LAMMPS on the same cached bed, same steps and dt,
1 thread vs 1 rank and p threads vs p MPI ranks; the rates, their ratio (also per loop
CPU-second) and the model differences, in peer.csv and peer.md."""

import os

from .beds import bench_config, make_bed
from .common import die, fmt, header_lines, int_list, write_csv, write_md
from .grainflow_jobs import Job, MpiJob, has_mpi, measure
from .lammps import LammpsJob, lammps_gamma_n, lammps_info, mean_mass, model_differences, write_lammps_input


def cmd_peer(ctx, grains=None, threads=None, steps=None, peer=None):
    a = ctx.args
    eng = ctx.eng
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
                # dt from grainflow itself (its default step for this bed).
                probe = gf.run(ctx, steps=1, keep=False)
                if not probe:
                    die("grainflow failed on the peer bed")
                inp, variables, conv = write_lammps_input(ctx, bed, steps, probe["dt"], t)
                jobs.append(LammpsJob(n, t, steps, inp, variables))
            # grainflow's MPI backend with t ranks, interleaved with the others (issue 19).
            mpi = (MpiJob("peer-n%d-mpi-np%d" % (n, t), n, t, detector="cells", steps=steps, config=cfg)
                   if t > 1 and has_mpi(ctx.grainflow) else None)
            gf.measure_setup(ctx)
            measure(ctx, jobs + ([mpi] if mpi else []))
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
            m = mpi.summary() if mpi else None
            if m:
                row["grainflow_mpi_ranks"] = t
                row["grainflow_mpi_pps"] = round(m["pps"])
                if lm and lm["pps"] > 0:
                    row["mpi_ratio"] = round(m["pps"] / lm["pps"], 4)
            rows.append(row)
            line = "peer N=%d, %d thread(s)/rank(s), %d steps: grainflow (%s, cells, %s) %s particle-steps/s [%s..%s]" % (
                n, t, steps, backend, g["integrator"] if g else eng.integrator, fmt(g["pps"]) if g else "-", fmt(g["pps_min"]) if g else "-", fmt(g["pps_max"]) if g else "-")
            if lm:
                line += "; LAMMPS (%d rank(s)) %s [%s..%s]; ratio grainflow/LAMMPS = %.3f" % (
                    t, fmt(lm["pps"]), fmt(lm["pps_min"]), fmt(lm["pps_max"]), ratio)
                if row.get("ratio_cpu"):
                    line += " (per CPU-second of the loop: %.3f)" % row["ratio_cpu"]
            if m:
                line += "; grainflow MPI (%d ranks) %s [%s..%s]%s" % (
                    t, fmt(m["pps"]), fmt(m["pps_min"]), fmt(m["pps_max"]),
                    ("; MPI/LAMMPS = %.3f" % row["mpi_ratio"]) if row.get("mpi_ratio") else "")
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
        ("step", ctx.info["step_note"]),
        ("LAMMPS input", "tools/lammps/in.bed: dimension 2, atom_style sphere, set density/disc (m = rho pi r^2), "
                         "pair_style gran/hooke/history Kn=%g Kt=%g gamma_n gamma_t=0 xmu=%g dampflag 0 limit_damping, "
                         "fix wall/gran hooke/history (xplane 0 W, yplane 0 NULL), fix nve/sphere disc (I = m r^2/2), "
                         "fix gravity, fix enforce2d, neighbor %g bin, neigh_modify delay 0 every 1 check yes, "
                         "comm_modify vel yes, newton off" % (eng.kn, eng.kt, eng.friction, eng.skin)),
        ("damping conversion", "grainflow: F_n = k_n delta + 2 zeta sqrt(k_n m_eff) d(delta)/dt; LAMMPS: F_n = k_n delta - "
                               "m_eff gamma_n v_n, so gamma_n = 2 zeta sqrt(k_n / m_eff): zeta = %g, m_eff = m_mean/2 for "
                               "grain pairs (gamma_n = %s), m_eff = m_mean for walls (gamma_n = %s)" % (
                                   eng.damping, fmt(lammps_gamma_n(eng, 0.5 * mean_mass(eng)), 5),
                                   fmt(lammps_gamma_n(eng, mean_mass(eng)), 5))),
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
    differences = model_differences(eng)
    for d in differences:
        md.append("- " + d)
    md.append("")
    write_md(os.path.join(ctx.out, "peer.md"), md)
    print("model differences grainflow vs LAMMPS:")
    for d in differences:
        print("  - " + d)
    print(ctx.info["step_note"])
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

