"""Fused steps change nothing (issue 12): a run with parallel.fuse = true (correct(n) and
predict(n+1) in one pass wherever no output reads the state between them) and the same run with
parallel.fuse = false write the same files bit for bit: state_hash and energy budget in
summary.json, trace.csv, strobe.csv, convection.csv, strobe_field.csv, final_state.csv, the VTK
frames and the checkpoints at the same steps. Over the 2D sample cut down (every output on, at
step cadences that the fused steps must skip around), Gear and Verlet, serial and TBB / OpenMP
with 2 threads; the 3D one; and time-based frame and checkpoint cadences. Also: most steps did
fuse (summary.json fused_steps), none did with fuse = false, and every output step is one that
did not (an observer reading a fused state stops the run with an internal error)."""
import filecmp
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

STEPS = 1500
FILES = ("trace.csv", "strobe.csv", "convection.csv", "strobe_field.csv", "final_state.csv")


def text_without_run_id(path):
    """The file's text but for lines naming the run id (the two runs' ids differ)."""
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return "".join(line for line in f if "run_id" not in line and not line.startswith("# grainflow run"))


def compare(c, tag, fused, plain):
    s1, s2 = gftest.summary(fused), gftest.summary(plain)
    c.equal(s1["state_hash"], s2["state_hash"], tag + ": state_hash")
    c.equal(s1["energy"], s2["energy"], tag + ": energy budget")
    c.equal((s1["contacts"], s1["wall_contacts"], s1["neighbour_rebuilds"]),
            (s2["contacts"], s2["wall_contacts"], s2["neighbour_rebuilds"]), tag + ": contacts and rebuilds")
    c.check(s1["fused_steps"] > STEPS // 2, tag + ": most steps fused (%d of %d)" % (s1["fused_steps"], STEPS))
    c.equal(s2["fused_steps"], 0, tag + ": parallel.fuse = false fuses no step")
    for name in FILES:
        a, b = text_without_run_id(os.path.join(fused, name)), text_without_run_id(os.path.join(plain, name))
        c.check(a == b, tag + ": " + name + " is the same")
    for stream in ("grains", "box", "contacts"):
        pvd = os.path.join(fused, stream + ".pvd")
        if not os.path.exists(pvd):
            continue
        frames = gftest.pvd_frames(pvd)
        c.equal(frames, gftest.pvd_frames(os.path.join(plain, stream + ".pvd")), tag + ": " + stream + ".pvd frames")
        # The grains' data (positions, velocities, forces) of each frame; the run id is only in
        # the .pvd's comment and field data of the box.
        if stream == "grains":
            same = all(filecmp.cmp(os.path.join(fused, f), os.path.join(plain, f), shallow=False)
                       or text_without_run_id(os.path.join(fused, f)) == text_without_run_id(os.path.join(plain, f))
                       for _, f in frames)
            c.check(same, tag + ": every grains frame is the same")
    c.equal(gftest.checkpoints(fused), gftest.checkpoints(plain), tag + ": checkpoints at the same steps")


def pair(c, a, tag, args):
    dirs = []
    for fuse in ("true", "false"):
        d = os.path.join(a.work, tag.replace(" ", "-").replace("/", "-") + "-" + fuse)
        rc, _, err = gftest.run(a.grainflow, ["run"] + args + ["--quiet", "--out", d, "--steps", str(STEPS),
                                                               "--set", "parallel.fuse=" + fuse])
        if not c.equal(rc, 0, tag + " fuse=" + fuse + ": exit code (" + err.strip() + ")"):
            return
        dirs.append(d)
    compare(c, tag, *dirs)
    print("%-26s %s, %d of %d steps fused" % (tag, gftest.summary(dirs[0])["state_hash"],
                                             gftest.summary(dirs[0])["fused_steps"], STEPS), flush=True)


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("fused_equality")
    for integrator in ("verlet", "gear"):
        for backend in ("serial", "tbb", "openmp"):
            pair(c, a, "%s/%s" % (integrator, backend), gftest.small_bnut(a.source, integrator, backend))
    pair(c, a, "3D verlet/tbb", gftest.small_bnut_3d(a.source, "verlet", "tbb"))
    pair(c, a, "time-based output", gftest.small_bnut(a.source) + [
        "--set", "output.every=0", "--set", "output.interval=1.0", "--set", "output.checkpoint_every=0",
        "--set", "output.checkpoint_interval=3.0", "--set", "observe.convection_phase=0.25"])
    c.finish()


if __name__ == "__main__":
    main()
