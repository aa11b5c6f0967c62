"""The `brazil` subcommand: the Brazil-nut sample's rate with and without its intruder, from the
poured bed as shipped and from the jittered lattice; written to brazil.csv and brazil.md."""

import os

from .common import SRC, fmt, header_lines, write_csv, write_md
from .grainflow_jobs import Job, measure


def cmd_brazil(ctx, steps=None):
    """The sample as shipped (a poured bed) vs the same with intruder_factor = 0, and both again
    from the jittered lattice (particles.layout = "random"). (Before the sample was poured it
    started on an exact square lattice, whose columns stayed stacked without the intruder: the
    literal pair then compared different packings; both pairs now settle into dense packings.)"""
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
            rows.append({"case": label, "layout": "random (jittered)" if "jittered" in label else "poured (as shipped)",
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
    md.append("As shipped the grains start from a poured bed (with and without the intruder a dense random packing); "
              "from the jittered lattice both settle into dense packings too, so in both pairs the difference is the "
              "intruder's cost.")
    md.append("")
    write_md(os.path.join(ctx.out, "brazil.md"), md)
    for k, v in losses.items():
        print("brazil nut (%s): %s particle-steps/s with the intruder, %s without: rate loss %.1f %%" % (
            "poured as shipped" if k == "intruder" else "jittered lattice", fmt(sums[k]["pps"]),
            fmt(sums["no-" + k]["pps"]), 100 * v))
    return losses, rows

