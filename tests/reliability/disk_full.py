"""A disk that fills up mid-run (row D1 of docs/bad_inputs.md): the output directory is a 640 KiB
tmpfs (room for the first checkpoint of the poured 300-grain bed and its frames, full long before
the end). The run must stop with exit code 4 and one line on stderr naming the file it could not
write, leaving complete trace rows, parseable .pvd files that list only existing files, and only
valid checkpoints: after the tmpfs is enlarged, `resume` finishes with the state_hash of an
uninterrupted run. Needs root (mount); exits 77 (skipped) when the mount is not allowed."""
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

STEPS = 3000


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("disk_full")
    c.equal(gftest.doc_rows(a.source, "D"), {"D1": 4}, "D rows of docs/bad_inputs.md")
    base = gftest.small_bnut(a.source, "verlet", "serial") + [
        "--steps", str(STEPS), "--set", "output.every=50", "--set", "output.checkpoint_every=100", "--quiet"]
    ref = os.path.join(a.work, "reference")
    rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", ref])
    if not c.equal(rc, 0, "reference run (" + err.strip() + ")"):
        c.finish()

    mnt = os.path.join(a.work, "small_disk")
    os.makedirs(mnt)
    m = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=640k", "tmpfs", mnt], capture_output=True, text=True)
    if m.returncode != 0:
        print("disk_full: skipped, cannot mount a tmpfs: " + (m.stderr.strip() or "mount failed"))
        sys.exit(gftest.SKIP)
    try:
        run_dir = os.path.join(mnt, "run")
        rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", run_dir])
        c.equal(rc, 4, "exit code on a full disk (stderr %r)" % err)
        lines = gftest.stderr_lines(err)
        c.equal(len(lines), 1, "lines on stderr %r" % lines)
        c.check(bool(lines) and re.match(r"^grainflow: cannot (write|rename) \S*" + re.escape(mnt) + r"/run/\S+: .+$", lines[0])
                is not None, "message names the file: %r" % lines[:1])
        c.check(bool(lines) and ("No space left on device" in lines[0] or "disk" in lines[0].lower()),
                "message says the disk is full: %r" % lines[:1])
        steps = gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0)
        c.check(bool(steps) and steps[-1] < STEPS, "stopped before the end")
        for stream in ("grains", "box", "contacts"):
            p = os.path.join(run_dir, stream + ".pvd")
            if os.path.exists(p):
                gftest.check_pvd(c, p, 0)
        names = gftest.checkpoints(run_dir)
        c.check(len(names) >= 1, "at least one checkpoint was written before the disk filled: %s" % names)

        subprocess.run(["mount", "-o", "remount,size=64m", mnt], check=True)
        rc, _, err = gftest.run(a.grainflow, ["resume", run_dir, "--quiet"])
        c.equal(rc, 0, "resume after freeing space (stderr %r)" % err)
        s = gftest.summary(run_dir)
        c.equal(s["steps"], STEPS, "steps after resume")
        c.equal(s["state_hash"], gftest.summary(ref)["state_hash"], "state_hash after disk full + resume")
        gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0, STEPS)
        gftest.check_pvd(c, os.path.join(run_dir, "grains.pvd"), 1)
    finally:
        subprocess.run(["umount", mnt])
    c.finish()


if __name__ == "__main__":
    main()
