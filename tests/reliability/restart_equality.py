"""Restart equality: `run` for 2T and `run` for T then `resume --steps T` end in the same
state_hash, on each backend (serial, tbb, openmp with 2 threads) and integrator (gear, verlet),
with the same trace.csv (complete rows, strictly increasing steps) and the same grains.pvd
(parsing, times increasing, files present). T is not a multiple of the checkpoint cadence, so
this also needs the checkpoint written at the end of a run. The same for the 3D sample cut down
(spheres: state, trace.csv, strobe.csv, the VTK series, one hash per integrator)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

T = 1500


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("restart_equality")
    hashes = {}
    for integrator in ("gear", "verlet"):
        for backend in ("serial", "tbb", "openmp"):
            tag = "%s/%s" % (integrator, backend)
            base = gftest.small_bnut(a.source, integrator, backend) + ["--quiet"]
            straight = os.path.join(a.work, integrator + "-" + backend + "-straight")
            split = os.path.join(a.work, integrator + "-" + backend + "-split")
            rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", straight, "--steps", str(2 * T)])
            if not c.equal(rc, 0, tag + ": run 2T exit code (" + err.strip() + ")"):
                continue
            rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", split, "--steps", str(T)])
            if not c.equal(rc, 0, tag + ": run T exit code (" + err.strip() + ")"):
                continue
            c.check(("checkpoint-%012d.gfc" % T) in gftest.checkpoints(split), tag + ": a checkpoint at the end of the run")
            first = gftest.summary(split)
            rc, _, err = gftest.run(a.grainflow, ["resume", split, "--steps", str(T), "--quiet"])
            if not c.equal(rc, 0, tag + ": resume exit code (" + err.strip() + ")"):
                continue
            s1, s2 = gftest.summary(straight), gftest.summary(split)
            hashes[tag] = (s1["state_hash"], s2["state_hash"], first["state_hash"])
            print("%-14s 2T %s   T+T %s   (at T: %s)" % (tag, s1["state_hash"], s2["state_hash"], first["state_hash"]))
            c.equal(s2["state_hash"], s1["state_hash"], tag + ": state_hash after T + resume T")
            c.check(s2["state_hash"] != first["state_hash"], tag + ": the resume moved the state")
            c.equal(s2["steps"], 2 * T, tag + ": summary steps")
            c.equal(s2["steps_this_run"], T, tag + ": summary steps_this_run")
            c.equal(s2["backend"], backend, tag + ": summary backend")
            c.check(s1["contacts"] > 20 and s1["wall_contacts"] > 0, tag + ": a dense system with contacts (%d, %d)"
                    % (s1["contacts"], s1["wall_contacts"]))
            c.check(s1["energy"]["dissipated_sliding"] > 0, tag + ": grains slid")
            steps = gftest.check_trace(c, os.path.join(split, "trace.csv"), 0, 2 * T)
            c.equal(len(steps), 2 * T // 100 + 1, tag + ": trace rows")
            (t1, id1), (t2, id2) = (gftest.trace_rows_text(os.path.join(d, "trace.csv")) for d in (straight, split))
            c.check(t1 == t2, tag + ": trace.csv equals the uninterrupted run's (but for the run id)")
            c.check(id2 is not None and id2 == gftest.summary(split).get("run_id"),
                    tag + ": the resumed run keeps its run id in trace.csv and summary.json")
            for stream in ("grains", "box", "contacts"):
                fr_split = gftest.check_pvd(c, os.path.join(split, stream + ".pvd"), 2 * T // 250 + 1)
                fr_straight = gftest.pvd_frames(os.path.join(straight, stream + ".pvd"))
                c.check(fr_split == fr_straight, tag + ": " + stream + ".pvd equals the uninterrupted run's")
            with open(os.path.join(straight, "convection.csv")) as f1, open(os.path.join(split, "convection.csv")) as f2:
                c.check(f1.read() == f2.read(), tag + ": convection.csv equals the uninterrupted run's")
    # 3D: the same for spheres (state, trace, frames; the strobe rows too).
    for integrator in ("gear", "verlet"):
        for backend in ("serial", "tbb", "openmp"):
            tag = "3D %s/%s" % (integrator, backend)
            base = gftest.small_bnut_3d(a.source, integrator, backend) + ["--quiet"]
            straight = os.path.join(a.work, "3d-" + integrator + "-" + backend + "-straight")
            split = os.path.join(a.work, "3d-" + integrator + "-" + backend + "-split")
            rc1, _, e1 = gftest.run(a.grainflow, ["run"] + base + ["--out", straight, "--steps", str(2 * T)])
            rc2, _, e2 = gftest.run(a.grainflow, ["run"] + base + ["--out", split, "--steps", str(T)])
            rc3, _, e3 = gftest.run(a.grainflow, ["resume", split, "--steps", str(T), "--quiet"])
            if not c.equal((rc1, rc2, rc3), (0, 0, 0), tag + ": exit codes (%s)" % (e1 + e2 + e3).strip()):
                continue
            s1, s2 = gftest.summary(straight), gftest.summary(split)
            print("%-18s 2T %s   T+T %s" % (tag, s1["state_hash"], s2["state_hash"]))
            c.equal(s2["state_hash"], s1["state_hash"], tag + ": state_hash after T + resume T")
            c.equal(s1["dimension"], 3, tag + ": summary dimension")
            # (Gear's t_c/200 covers 15 t_c in 2T: the spheres are still landing. Verlet's bed has
            # about 100 contacts (exactly 100 since its first half kick uses the start forces).)
            c.check(s1["contacts"] >= (50 if integrator == "verlet" else 1) and s1["wall_contacts"] > 0,
                    tag + ": a bed with contacts (%d, %d)" % (s1["contacts"], s1["wall_contacts"]))
            hashes[tag] = (s1["state_hash"], s2["state_hash"], s1["state_hash"])
            for name in ("trace.csv", "strobe.csv"):
                (t1, _), (t2, _) = (gftest.trace_rows_text(os.path.join(d, name)) for d in (straight, split))
                c.check(t1 == t2, tag + ": " + name + " equals the uninterrupted run's")
            for stream in ("grains", "box", "contacts"):
                fr_split = gftest.check_pvd(c, os.path.join(split, stream + ".pvd"), 2 * T // 250 + 1)
                c.check(fr_split == gftest.pvd_frames(os.path.join(straight, stream + ".pvd")),
                        tag + ": " + stream + ".pvd equals the uninterrupted run's")

    # Time-based cadences: frames every 1.0 and checkpoints every 3.0 time units (plus the
    # sample's stroboscopic frames). The resumed run must take its frames at the same steps.
    tag = "verlet/serial, time-based output"
    base = gftest.small_bnut(a.source) + ["--set", "output.every=0", "--set", "output.interval=1.0",
                                          "--set", "output.checkpoint_every=0", "--set", "output.checkpoint_interval=3.0",
                                          "--quiet"]
    straight, split = os.path.join(a.work, "time-straight"), os.path.join(a.work, "time-split")
    rc1, _, e1 = gftest.run(a.grainflow, ["run"] + base + ["--out", straight, "--steps", str(2 * T)])
    rc2, _, e2 = gftest.run(a.grainflow, ["run"] + base + ["--out", split, "--steps", str(T)])
    rc3, _, e3 = gftest.run(a.grainflow, ["resume", split, "--steps", str(T), "--quiet"])
    if c.equal((rc1, rc2, rc3), (0, 0, 0), tag + ": exit codes (%s)" % (e1 + e2 + e3).strip()):
        c.equal(gftest.summary(split)["state_hash"], gftest.summary(straight)["state_hash"], tag + ": state_hash")
        fr_straight = gftest.pvd_frames(os.path.join(straight, "grains.pvd"))
        fr_split = gftest.check_pvd(c, os.path.join(split, "grains.pvd"), 10)
        c.check(fr_split == fr_straight, tag + ": grains.pvd equals the uninterrupted run's:\n  %s\n  %s"
                % (fr_split, fr_straight))
        ck = [gftest.checkpoint_step(n) for n in gftest.checkpoints(split)]
        ck_straight = [gftest.checkpoint_step(n) for n in gftest.checkpoints(straight)]
        c.equal(ck, ck_straight, tag + ": the same checkpoint steps")

    # Every backend computes the same numbers: one hash per integrator.
    for integrator in ("gear", "verlet"):
        values = {v[0] for k, v in hashes.items() if k.startswith(integrator)}
        c.check(len(values) == 1, integrator + ": all backends give one state_hash: %s" % sorted(values))
        values = {v[0] for k, v in hashes.items() if k.startswith("3D " + integrator)}
        c.check(len(values) == 1, "3D " + integrator + ": all backends give one state_hash: %s" % sorted(values))
    c.finish()


if __name__ == "__main__":
    main()
