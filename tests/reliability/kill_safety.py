"""Kill safety with real processes.

SIGKILL: `grainflow run` is killed mid-run after a checkpoint, its first resume is killed too;
each time trace.csv must hold only complete rows with increasing steps and every .pvd must parse
as XML and list only files that exist. The last `resume` reaches the configured step count with
the state_hash, trace.csv and frame lists of an uninterrupted run.

SIGINT / SIGTERM: the run stops with exit code 6 and one line on stderr after writing a
checkpoint at the step it names; `resume` then finishes with the uninterrupted run's state.

3D: a sphere run killed after a checkpoint resumes to the uninterrupted run's state and trace."""
import os
import re
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

STEPS = 10000


def start(binary, args):
    env = dict(os.environ)
    env.setdefault("OMP_WAIT_POLICY", "passive")
    return subprocess.Popen([binary] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, env=env)


def wait_for_checkpoint_after(proc, run_dir, min_step, timeout=120):
    """Waits until a checkpoint newer than min_step exists; returns False if proc ended first."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            return False
        names = gftest.checkpoints(run_dir)
        if names and gftest.checkpoint_step(names[-1]) > min_step:
            return True
        time.sleep(0.005)
    return False


def check_consistent(c, tag, run_dir):
    """What a kill may leave: complete trace rows, parseable .pvd files naming existing files."""
    steps = gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0)
    for stream in ("grains", "box", "contacts"):
        path = os.path.join(run_dir, stream + ".pvd")
        if c.check(os.path.isfile(path), tag + ": " + stream + ".pvd exists"):
            gftest.check_pvd(c, path)
    return steps


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("kill_safety")
    base = gftest.small_bnut(a.source, "verlet", "serial") + ["--steps", str(STEPS), "--quiet"]

    ref = os.path.join(a.work, "reference")
    rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", ref])
    if not c.equal(rc, 0, "reference run (" + err.strip() + ")"):
        c.finish()
    want = gftest.summary(ref)["state_hash"]
    ref_trace, _ = gftest.trace_rows_text(os.path.join(ref, "trace.csv"))
    ref_frames = gftest.pvd_frames(os.path.join(ref, "grains.pvd"))

    # --- SIGKILL, twice --------------------------------------------------------------------
    run_dir = os.path.join(a.work, "killed")
    proc = start(a.grainflow, ["run"] + base + ["--out", run_dir])
    ok = wait_for_checkpoint_after(proc, run_dir, 400)  # at least two checkpoints written
    c.check(ok, "run was still going after its second checkpoint (raise STEPS if the machine is fast)")
    proc.kill()
    proc.communicate()
    c.equal(proc.returncode, -signal.SIGKILL, "killed run's status")
    steps = check_consistent(c, "after SIGKILL of run", run_dir)
    c.check(not steps or steps[-1] < STEPS, "the run was killed before its end")
    killed_at = gftest.checkpoint_step(gftest.checkpoints(run_dir)[-1])

    proc = start(a.grainflow, ["resume", run_dir, "--quiet"])
    ok = wait_for_checkpoint_after(proc, run_dir, killed_at + 400)
    c.check(ok, "resume was still going after two more checkpoints")
    proc.kill()
    proc.communicate()
    check_consistent(c, "after SIGKILL of resume", run_dir)

    rc, _, err = gftest.run(a.grainflow, ["resume", run_dir, "--quiet"])
    c.equal(rc, 0, "final resume exit code (" + err.strip() + ")")
    s = gftest.summary(run_dir)
    c.equal(s["steps"], STEPS, "steps after the final resume")
    c.equal(s["state_hash"], want, "state_hash after two kills and resumes")
    gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0, STEPS)
    c.check(gftest.trace_rows_text(os.path.join(run_dir, "trace.csv"))[0] == ref_trace,
            "trace.csv equals the uninterrupted run's (but for the run id)")
    frames = gftest.check_pvd(c, os.path.join(run_dir, "grains.pvd"), STEPS // 250 + 1)
    c.check(frames == ref_frames, "grains.pvd lists the frames of the uninterrupted run")
    # A finished run: resume has nothing to do and changes nothing.
    before = {n: open(os.path.join(run_dir, n), "rb").read() for n in ("summary.json", "trace.csv", "grains.pvd")}
    rc, _, err = gftest.run(a.grainflow, ["resume", run_dir])
    c.equal(rc, 0, "resume of a finished run (" + err.strip() + ")")
    c.check("is at step %d (target %d): nothing to run" % (STEPS, STEPS) in err, "says there is nothing to run: %r" % err)
    after = {n: open(os.path.join(run_dir, n), "rb").read() for n in before}
    c.check(after == before, "resume of a finished run leaves summary.json, trace.csv, grains.pvd as they were")

    # --- 3D: SIGKILL after a checkpoint, resume to the uninterrupted run's state ----------------
    steps3 = 6000
    base3 = gftest.small_bnut_3d(a.source, "verlet", "serial") + ["--steps", str(steps3), "--quiet"]
    ref3 = os.path.join(a.work, "reference-3d")
    rc, _, err = gftest.run(a.grainflow, ["run"] + base3 + ["--out", ref3])
    if c.equal(rc, 0, "3D reference run (" + err.strip() + ")"):
        run_dir = os.path.join(a.work, "killed-3d")
        proc = start(a.grainflow, ["run"] + base3 + ["--out", run_dir])
        ok = wait_for_checkpoint_after(proc, run_dir, 400)
        c.check(ok, "3D run was still going after its second checkpoint")
        proc.kill()
        proc.communicate()
        steps = check_consistent(c, "3D, after SIGKILL of run", run_dir)
        c.check(not steps or steps[-1] < steps3, "3D: the run was killed before its end")
        rc, _, err = gftest.run(a.grainflow, ["resume", run_dir, "--quiet"])
        c.equal(rc, 0, "3D resume exit code (" + err.strip() + ")")
        c.equal(gftest.summary(run_dir)["state_hash"], gftest.summary(ref3)["state_hash"],
                "3D state_hash after a kill and resume")
        c.check(gftest.trace_rows_text(os.path.join(run_dir, "trace.csv"))[0] ==
                gftest.trace_rows_text(os.path.join(ref3, "trace.csv"))[0], "3D trace.csv equals the uninterrupted run's")

    # --- SIGINT, SIGTERM ------------------------------------------------------------------------
    for sig, name in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
        run_dir = os.path.join(a.work, name.lower())
        proc = start(a.grainflow, ["run"] + base + ["--out", run_dir])
        ok = wait_for_checkpoint_after(proc, run_dir, 0)
        c.check(ok, name + ": run was still going after its first checkpoint")
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            c.check(False, name + ": the run did not stop within 60 s")
        c.equal(proc.returncode, 6, name + ": exit code")
        lines = gftest.stderr_lines(err)
        c.equal(len(lines), 1, name + ": lines on stderr " + repr(lines))
        m = re.search(r"stopped by signal " + name + r" at step (\d+); a checkpoint was written, continue with: "
                      r"grainflow resume ", err)
        if c.check(m is not None, name + ": message " + repr(err)):
            at = int(m.group(1))
            c.check(at < STEPS, name + ": stopped before the end")
            names = gftest.checkpoints(run_dir)
            c.check(bool(names) and names[-1] == "checkpoint-%012d.gfc" % at,
                    name + ": the newest checkpoint is at step %d: %s" % (at, names))
            s = gftest.summary(run_dir)
            c.equal(s["status"], "interrupted", name + ": summary status")
            c.equal(s["steps"], at, name + ": summary steps")
        check_consistent(c, name, run_dir)
        rc, _, err = gftest.run(a.grainflow, ["resume", run_dir, "--quiet"])
        c.equal(rc, 0, name + ": resume exit code (" + err.strip() + ")")
        s = gftest.summary(run_dir)
        c.equal(s["steps"], STEPS, name + ": steps after resume")
        c.equal(s["status"], "ok", name + ": status after resume")
        c.equal(s["state_hash"], want, name + ": state_hash after interrupt + resume")
        gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0, STEPS)
    c.equal(gftest.doc_rows(a.source, "S"), {"S1": 6}, "S rows of docs/bad_inputs.md")
    c.finish()


if __name__ == "__main__":
    main()
