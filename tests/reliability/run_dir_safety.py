"""A run directory belongs to one run (docs/bad_inputs.md, rows R..): the lock keeps a second
process out at once (two real processes), a stale lock of a killed process does not block,
SIGHUP and SIGPIPE stop a run like SIGTERM (checkpoint, exit 6), and running out of memory in a
`ulimit -v` child ends in exit 4 naming the stage. Checks that every R row of the document has a
case here and that the exit codes agree."""
import os
import re
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

CODES = {}


def start(binary, args):
    e = dict(os.environ)
    e.setdefault("OMP_WAIT_POLICY", "passive")
    return subprocess.Popen([binary] + args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=e)


def wait_for(path, timeout=30.0):
    t0 = time.monotonic()
    while not os.path.exists(path):
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.02)
    return True


def long_run_args(a, out, steps="60000"):
    sample = os.path.join(a.source, "samples", "brazil_nut.toml")
    return ["run", sample, "--out", out, "--steps", steps, "--set", "output.vtk=false",
            "--set", "output.checkpoint_every=2000"]


def case_lock(a, c, work):
    """R1: a second run into the same --out while the first runs: exit 4 at once, naming the pid."""
    CODES["R1"] = 4
    out = os.path.join(work, "lock")
    first = start(a.grainflow, long_run_args(a, out) + ["--quiet"])
    c.check(wait_for(os.path.join(out, "trace.csv")), "R1: the first run started")
    t0 = time.monotonic()
    rc, _, err = gftest.run(a.grainflow, long_run_args(a, out) + ["--overwrite"])
    took = time.monotonic() - t0
    c.equal(rc, 4, "R1: second run's exit code (%r)" % err)
    c.check(re.search(r"^grainflow: \S+/lock: directory in use by pid %d \(another grainflow run or resume; wait for "
                      r"it or choose another --out\)$" % first.pid, err.strip()) is not None, "R1: message %r" % err)
    c.check(took < 2.0, "R1: refused at once (%.2f s)" % took)
    # R2: a resume of the same directory meanwhile: refused the same way.
    CODES["R2"] = 4
    rc, _, err = gftest.run(a.grainflow, ["resume", out])
    c.equal(rc, 4, "R2: resume while the run holds the directory (%r)" % err)
    c.check("directory in use by pid %d" % first.pid in err, "R2: message %r" % err)
    # R3: a stale lock: kill -9 the holder, then resume takes the directory over.
    CODES["R3"] = 0
    c.check(wait_for(os.path.join(out, "checkpoint-000000002000.gfc")), "R3: a checkpoint exists")
    first.kill()
    first.wait()
    rc, _, err = gftest.run(a.grainflow, ["resume", out, "--steps", "10", "--quiet"])
    c.equal(rc, 0, "R3: resume after the holder was killed (%r)" % err)
    c.equal(gftest.summary(out)["status"], "ok", "R3: the resumed run finished")


def case_signal(a, c, work, sig, rid):
    """R4/R5: SIGHUP / SIGPIPE stop the run with a checkpoint and exit 6."""
    CODES[rid] = 6
    out = os.path.join(work, rid)
    name = signal.Signals(sig).name
    if sig == signal.SIGPIPE:
        # The user's case: `grainflow run ... 2>&1 | head -1`. The reader takes the start line and
        # goes away; the next progress line (after 5 s) finds the pipe closed.
        p = subprocess.Popen([a.grainflow] + long_run_args(a, out), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, env=dict(os.environ, OMP_WAIT_POLICY="passive"))
        first_line = p.stderr.readline()
        p.stderr.close()
        rc = p.wait(timeout=120)
        err = ""
        c.check(first_line.startswith(b"grainflow: "), "%s: the start line was read (%r)" % (rid, first_line))
    else:
        p = start(a.grainflow, long_run_args(a, out))
        c.check(wait_for(os.path.join(out, "trace.csv")), rid + ": the run started")
        time.sleep(0.5)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        rc = p.returncode
        c.check(re.search(r"^grainflow: stopped by signal %s at step \d+; a checkpoint was written, continue with: "
                          r"grainflow resume \S+$" % name, gftest.stderr_lines(err)[-1]) is not None,
                "%s: message %r" % (rid, err))
    c.equal(rc, 6, "%s: exit code after %s" % (rid, name))
    s = gftest.summary(out)
    c.equal(s["status"], "interrupted", rid + ": summary.json says interrupted")
    c.check(len(gftest.checkpoints(out)) >= 1, rid + ": a checkpoint to resume from")
    rc, _, err = gftest.run(a.grainflow, ["resume", out, "--steps", "10", "--quiet"])
    c.equal(rc, 0, "%s: resumes (%r)" % (rid, err))


def case_memory(a, c, work):
    """R6: an allocation failing under `ulimit -v` ends in exit 4 naming the stage, not 'internal error'."""
    CODES["R6"] = 4
    if os.environ.get("GRAINFLOW_SANITIZED"):
        print("R6 skipped: a sanitizer's shadow memory cannot be reserved under ulimit -v")
        return
    out = os.path.join(work, "memory")
    cfg = os.path.join(work, "big.toml")
    with open(cfg, "w") as f:
        f.write("[simulation]\nsteps = 10\n[particles]\ncount = 3000000\n[box]\nwidth = 4000.0\nheight = 4000.0\n"
                "[output]\nvtk = false\n")
    cmd = "ulimit -v 600000; exec '%s' run '%s' --out '%s' --max-memory 100G --quiet" % (a.grainflow, cfg, out)
    p = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=240, stdin=subprocess.DEVNULL,
                       env=dict(os.environ, OMP_WAIT_POLICY="passive"))
    c.equal(p.returncode, 4, "R6: exit code under ulimit -v (%r)" % p.stderr)
    lines = gftest.stderr_lines(p.stderr)
    c.equal(len(lines), 1, "R6: one line %r" % lines)
    c.check(bool(lines) and re.search(r"^grainflow: out of memory while \w[\w ]+ \(see --max-memory and the memory "
                                      r"estimate of the start line\)$", lines[0]) is not None, "R6: message %r" % lines)


def case_setup_signal(a, c, work):
    """R7: SIGTERM during a long set-up (3e6 grains generated and checked): stops at once with
    exit 6, and nothing is written (no output directory)."""
    CODES["R7"] = 6
    out = os.path.join(work, "setup")
    cfg = os.path.join(work, "setup.toml")
    with open(cfg, "w") as f:
        f.write("[simulation]\nsteps = 10\n[particles]\ncount = 3000000\n[box]\nwidth = 4000.0\nheight = 4000.0\n"
                "[output]\nvtk = false\n")
    p = start(a.grainflow, ["run", cfg, "--out", out, "--max-memory", "100G"])
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    _, err = p.communicate(timeout=120)
    took = time.monotonic() - t0
    c.equal(p.returncode, 6, "R7: exit code after SIGTERM in set-up (%r)" % err)
    c.check(re.search(r"^grainflow: stopped by (signal SIGTERM|a signal) during set-up.*nothing was written$",
                      err.strip()) is not None, "R7: message %r" % err)
    c.check(not os.path.exists(out), "R7: no output directory")
    c.check(took < 5.0, "R7: stopped within seconds (%.2f s)" % took)


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("run_dir_safety")
    os.makedirs(a.work, exist_ok=True)
    case_lock(a, c, a.work)
    case_signal(a, c, a.work, signal.SIGHUP, "R4")
    case_signal(a, c, a.work, signal.SIGPIPE, "R5")
    case_memory(a, c, a.work)
    case_setup_signal(a, c, a.work)
    rows = gftest.doc_rows(a.source, "R")
    c.check(sorted(rows) == sorted(CODES), "docs/bad_inputs.md R rows %s vs cases %s" % (sorted(rows), sorted(CODES)))
    for k, code in CODES.items():
        if k in rows:
            c.equal(rows[k], code, k + ": exit code in docs/bad_inputs.md")
    c.finish()


if __name__ == "__main__":
    main()
