"""`mpirun -np R grainflow run` (issue 19): one state_hash across rank counts and against the serial
run, on the 2D sample cut down (Verlet and Gear, TBB threads inside the ranks) and on the 3D one;
grains did migrate and ghosts were exchanged (summary.json decomposition); a bad input is reported
once, by rank 0, with the serial run's exit code. The outputs, gathered on rank 0, are the serial
run's byte for byte: trace.csv (but its run id line; the energy budget's columns included: its
sums are exact), the VTK frames (.vtp) and their .pvd series, strobe.csv, convection.csv/.vti,
strobe_field.csv/.vti, final_state.csv; summary.json's not_written names nothing; its checkpoints every T of simulated time come at the serial run's steps. Run
by ctest with --grainflow BIN --source SRC --work DIR; exits 77 (skipped) without mpirun. And
restart across rank counts: checkpoints written by 2 ranks resume on 1 (a serial run) and on 3 ranks
to the straight serial run's state, with the outputs of a serial run stopped and resumed at the same
step (trace rows appended under the same run id), and 2 ranks resume a serial run's checkpoint (the
full sample, its energy budget and observers on)."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "reliability"))
import gftest  # noqa: E402

STEPS = "1500"


def env():
    e = dict(os.environ)
    e.update({"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
              "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMP_WAIT_POLICY": "passive"})
    return e


def mpirun(ranks, args, timeout=240):
    cmd = ["mpirun", "--oversubscribe", "-np", str(ranks)] + args
    p = subprocess.run(cmd, capture_output=True, text=True, env=env(), timeout=timeout)
    return p.returncode, p.stdout, p.stderr


# The trace columns of the energy budget: a decomposed run does not keep it (their values stay
# those of its start).
BUDGET = ("wall_work", "dissipated_normal", "dissipated_tangential", "dissipated_sliding", "dissipated_rolling")
# Files of a run directory that name the run or its ranks (and so differ from the serial run's).
OWN = ("config.toml", "summary.json")


def run_files(d):
    """Every file under d but the checkpoints, as paths relative to d."""
    out = []
    for base, _, files in os.walk(d):
        for f in files:
            rel = os.path.relpath(os.path.join(base, f), d)
            if not (f.startswith("checkpoint-") and f.endswith(".gfc")) and not rel.startswith("failed"):
                out.append(rel)
    return sorted(out)


def rows_text(path, drop=()):
    """A trace.csv or strobe.csv without its run id line and without the columns named in drop;
    and the run id."""
    text, run_id = gftest.trace_rows_text(path)
    if not drop:
        return text, run_id
    lines = text.split("\n")
    keep = [k for k, h in enumerate(lines[0].split(",")) if h not in drop]
    return "\n".join(",".join(l.split(",")[k] for k in keep) if l else l for l in lines), run_id


def compare_outputs(c, want_dir, got_dir, what, drop=(), only=lambda f: True):
    """got_dir's outputs against want_dir's, byte for byte: the same files, each the same bytes,
    but trace.csv and strobe.csv past their run id line (trace.csv without the columns of drop).
    Returns the number of files compared."""
    want, got = [f for f in run_files(want_dir) if only(f)], [f for f in run_files(got_dir) if only(f)]
    c.equal(got, want, what + ": the same files")
    n = 0
    for f in want:
        if f in OWN or f not in got:
            continue
        a, b = os.path.join(want_dir, f), os.path.join(got_dir, f)
        if f in ("trace.csv", "strobe.csv"):
            same = rows_text(a, drop if f == "trace.csv" else ())[0] == rows_text(b, drop if f == "trace.csv" else ())[0]
        else:
            with open(a, "rb") as fa, open(b, "rb") as fb:
                same = fa.read() == fb.read()
        c.check(same, "%s: %s differs from the serial run's" % (what, f))
        n += 1
    return n


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("mpi_runs")
    if not shutil.which("mpirun"):
        print("mpi_runs: no mpirun: skipped")
        sys.exit(gftest.SKIP)
    cases = [("2D verlet", gftest.small_bnut(a.source, "verlet", "serial")),
             ("2D gear", gftest.small_bnut(a.source, "gear", "serial")),
             ("3D verlet", gftest.small_bnut_3d(a.source, "verlet", "serial"))]
    for tag, base in cases:
        base = base + ["--steps", STEPS, "--quiet", "--set", "output.checkpoint_every=0"]
        serial = os.path.join(a.work, tag.replace(" ", "-") + "-serial")
        rc, _, err = gftest.run(a.grainflow, ["run"] + base + ["--out", serial])
        if not c.equal(rc, 0, tag + " serial: exit code (" + err.strip() + ")"):
            continue
        want = gftest.summary(serial)["state_hash"]
        ranks = (1, 2, 3) if tag.startswith("2D") else (2, 3)
        for r in ranks:
            out = os.path.join(a.work, "%s-np%d" % (tag.replace(" ", "-"), r))
            rc, _, err = mpirun(r, [a.grainflow, "run"] + base + ["--out", out])
            if not c.equal(rc, 0, "%s np %d: exit code (%s)" % (tag, r, err.strip()[-300:])):
                continue
            s = gftest.summary(out)
            d = s["decomposition"]
            print("%-10s np %d: %s (serial %s), halo %.3f, %d migrated, %d cuts" % (
                tag, r, s["state_hash"], want, d["halo_fraction"], d["migrated"], d["cuts"]), flush=True)
            c.equal(s["state_hash"], want, "%s np %d: state_hash" % (tag, r))
            # Fused at the serial run's steps: unfused (and gathered) only where an output reads the state.
            c.equal(s["fused_steps"], gftest.summary(serial)["fused_steps"], "%s np %d: fused steps" % (tag, r))
            c.equal(s["ranks"], r, "%s np %d: summary ranks" % (tag, r))
            c.equal(sum(d["owned"]), s["particles"], "%s np %d: every grain owned once" % (tag, r))
            if r > 1:
                c.check(sum(d["ghosts"]) > 0, "%s np %d: ghosts were exchanged" % (tag, r))
            c.equal(s["not_written"], [], "%s np %d: the summary names no output it did not write" % (tag, r))
            n = compare_outputs(c, serial, out, "%s np %d" % (tag, r))
            c.check(n >= 20, "%s np %d: %d output files compared" % (tag, r, n))
            for f in ("trace.csv", "final_state.csv", "grains.pvd", "contacts.pvd", "wall_contacts.pvd", "box.pvd",
                      "strobe.csv") + (("convection.csv", "convection.vti", "strobe_field.csv") if tag.startswith("2D") else ()):
                c.check(os.path.exists(os.path.join(out, f)), "%s np %d: %s written" % (tag, r, f))
            # The energy budget is on in the sample: its columns, compared above byte for byte, move.
            header, rows, _ = gftest.read_trace(os.path.join(out, "trace.csv"))
            c.check(any(float(row[header.index(b)]) != 0.0 for row in rows for b in BUDGET),
                    "%s np %d: the energy budget's trace columns are written" % (tag, r))
    # Checkpoints every T of simulated time (T = 333.5 dt: at steps 334, 667, ...), as the serial run's.
    base = gftest.small_bnut(a.source, "verlet", "serial") + ["--steps", "1000", "--quiet", "--set",
                                                              "output.checkpoint_every=0"]
    dt = gftest.summary(os.path.join(a.work, "2D-verlet-serial"))["dt"]
    base += ["--set", "output.checkpoint_interval=%.17g" % (333.5 * dt)]
    serial = os.path.join(a.work, "interval-serial")
    gftest.run(a.grainflow, ["run"] + base + ["--out", serial])
    out = os.path.join(a.work, "interval-np2")
    rc, _, err = mpirun(2, [a.grainflow, "run"] + base + ["--out", out])
    if c.equal(rc, 0, "checkpoint_interval np 2: exit code (%s)" % err.strip()[-300:]):
        want = gftest.checkpoints(serial)
        c.check(len(want) >= 2, "checkpoint_interval: the serial run wrote %r" % want)
        c.equal(gftest.checkpoints(out), want, "checkpoint_interval np 2: the serial run's checkpoint steps")
    # TBB threads inside the ranks.
    base = gftest.small_bnut(a.source, "verlet", "tbb") + ["--steps", STEPS, "--quiet",
                                                           "--set", "output.checkpoint_every=0"]
    serial = os.path.join(a.work, "tbb-serial")
    gftest.run(a.grainflow, ["run"] + base + ["--out", serial])
    out = os.path.join(a.work, "tbb-np2")
    rc, _, err = mpirun(2, [a.grainflow, "run"] + base + ["--out", out])
    if c.equal(rc, 0, "np 2 x TBB 2: exit code (%s)" % err.strip()[-300:]):
        c.equal(gftest.summary(out)["state_hash"], gftest.summary(serial)["state_hash"], "np 2 x TBB 2: state_hash")
        c.equal(gftest.summary(out)["threads_per_rank"], 2, "np 2 x TBB 2: threads per rank")
        compare_outputs(c, serial, out, "np 2 x TBB 2")
    # Restart across rank counts: 2 ranks write checkpoints for T steps; a serial `resume` and a
    # 3-rank one go on for T more; both end in the straight serial 2T run's state.
    half = 750
    base = gftest.small_bnut(a.source, "verlet", "serial") + ["--quiet", "--set", "output.checkpoint_every=250"]
    straight = os.path.join(a.work, "restart-straight")
    gftest.run(a.grainflow, ["run"] + base + ["--out", straight, "--steps", str(2 * half)])
    want = gftest.summary(straight)["state_hash"]
    # The serial run stopped at T and resumed: its outputs are what a resumed run writes (the
    # trace row at T, the last state's frame at T).
    split = os.path.join(a.work, "restart-serial-split")
    gftest.run(a.grainflow, ["run"] + base + ["--out", split, "--steps", str(half)])
    gftest.run(a.grainflow, ["resume", split, "--steps", str(half), "--quiet"])
    first = os.path.join(a.work, "restart-np2")
    rc, _, err = mpirun(2, [a.grainflow, "run"] + base + ["--out", first, "--steps", str(half)])
    if c.equal(rc, 0, "restart: np 2 for T: exit code (%s)" % err.strip()[-300:]):
        c.check(("checkpoint-%012d.gfc" % half) in gftest.checkpoints(first), "restart: np 2 wrote its end checkpoint")
        # At its target: nothing to run, the directory left as it is (as a serial resume).
        with open(os.path.join(first, "summary.json")) as f:
            before = f.read()
        rc, out, err = mpirun(2, [a.grainflow, "resume", first])
        c.equal(rc, 0, "restart: np 2 resume at the target: exit code (%s)" % err.strip()[-300:])
        c.check("nothing to run" in out, "restart: np 2 resume at the target says so (%r)" % out[-200:])
        with open(os.path.join(first, "summary.json")) as f:
            c.check(f.read() == before, "restart: np 2 resume at the target leaves summary.json alone")
        for tag, cmd in (("serial", None), ("np 3", 3)):
            d = first + "-" + tag.replace(" ", "")
            shutil.copytree(first, d)
            args = ["resume", d, "--steps", str(half), "--quiet"]
            rc, _, err = gftest.run(a.grainflow, args) if cmd is None else mpirun(cmd, [a.grainflow] + args)
            if c.equal(rc, 0, "restart: resume %s: exit code (%s)" % (tag, err.strip()[-300:])):
                got = gftest.summary(d)["state_hash"]
                print("restart: np 2 for %d steps, then %s resume for %d: %s (straight serial %s)" % (
                    half, tag, half, got, want), flush=True)
                c.equal(got, want, "restart: np 2 then %s resume: state_hash of the straight run" % tag)
                compare_outputs(c, split, d, "restart: np 2 then %s resume" % tag)
                c.equal(gftest.trace_rows_text(os.path.join(d, "trace.csv"))[1],
                        gftest.trace_rows_text(os.path.join(first, "trace.csv"))[1],
                        "restart: np 2 then %s resume: trace.csv keeps its run id" % tag)
        # 2 ranks resume the serial run's checkpoint at T.
        d = os.path.join(a.work, "restart-serial-np2")
        gftest.run(a.grainflow, ["run"] + base + ["--out", d, "--steps", str(half), "--set",
                                                  "simulation.energy_budget=false"])
        rc, _, err = mpirun(2, [a.grainflow, "resume", d, "--steps", str(half), "--quiet"])
        if c.equal(rc, 0, "restart: serial then np 2 resume: exit code (%s)" % err.strip()[-300:]):
            c.equal(gftest.summary(d)["state_hash"], want, "restart: serial then np 2 resume: state_hash")
            # (that serial run had the budget off, the straight one on)
            compare_outputs(c, split, d, "restart: serial then np 2 resume", drop=BUDGET)
    # A serial run's checkpoint, with the outputs a decomposed run does not write (the sample's
    # energy budget, convection, strobe), resumed by 2 ranks.
    serial_first = os.path.join(a.work, "restart-serial-first")
    sbase = [os.path.join(a.source, "samples", "brazil_nut.toml"), "--quiet", "--set", "output.vtk=false",
             "--set", "output.checkpoint_every=100"]
    rc, _, err = gftest.run(a.grainflow, ["run"] + sbase + ["--out", serial_first, "--steps", "300"])
    if c.equal(rc, 0, "serial run with checkpoints: exit code (%s)" % err.strip()):
        full = os.path.join(a.work, "restart-serial-full")
        gftest.run(a.grainflow, ["run"] + sbase + ["--out", full, "--steps", "500"])
        rc, _, err = mpirun(2, [a.grainflow, "resume", serial_first, "--steps", "200", "--quiet"])
        if c.equal(rc, 0, "np 2 resumes a serial checkpoint: exit code (%s)" % err.strip()[-300:]):
            c.equal(gftest.summary(serial_first)["state_hash"], gftest.summary(full)["state_hash"],
                    "np 2 resumes a serial checkpoint: the straight serial run's state_hash")
            # The observers go on from the checkpoint's accumulators.
            for f in ("convection.csv", "convection.vti", "strobe_field.csv", "strobe_field.vti"):
                with open(os.path.join(serial_first, f), "rb") as fa, open(os.path.join(full, f), "rb") as fb:
                    c.check(fa.read() == fb.read(), "np 2 resumes a serial checkpoint: %s is the straight run's" % f)
    # An I/O error on rank 0 (a frame's file name taken by a directory) stops every rank: one
    # line, the serial run's exit code (4).
    ioerr = os.path.join(a.work, "io-error")
    base = gftest.small_bnut(a.source, "verlet", "serial") + ["--quiet"]
    rc, _, err = mpirun(2, [a.grainflow, "run"] + base + ["--out", ioerr, "--steps", "400"])
    if c.equal(rc, 0, "I/O error: the first 400 steps (%s)" % err.strip()[-300:]):
        os.mkdir(os.path.join(ioerr, "grains", "grains_000500.vtp"))
        rc, _, err = mpirun(3, [a.grainflow, "resume", ioerr, "--steps", "400", "--quiet"])
        lines = [l for l in err.splitlines() if l.startswith("grainflow:")]
        c.equal(rc, 4, "I/O error on rank 0 under mpirun: exit code")
        c.equal(len(lines), 1, "I/O error on rank 0 under mpirun: one message (got %r)" % lines)
        c.check(lines and "grains_000500.vtp" in lines[0], "the I/O error names the file")
    # A stop signal to one rank (as a batch system signals the ranks; mpirun forwards SIGTERM
    # and SIGINT the same way): every rank stops after the same step with its checkpoint, exit
    # 6, summary.json "interrupted", one message; resumed by 3 ranks for 300 more steps, the
    # state of the straight serial run to that step.
    sig = os.path.join(a.work, "signal")
    base = gftest.small_bnut(a.source, "verlet", "serial") + ["--quiet", "--set", "output.checkpoint_every=0",
                                                              "--set", "output.vtk=false"]
    p = subprocess.Popen(["mpirun", "--oversubscribe", "-np", "2", a.grainflow, "run"] + base +
                         ["--out", sig, "--steps", "100000000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env())
    try:
        trace = os.path.join(sig, "trace.csv")  # (rank 0 writes row 0 as the stepping starts)
        deadline = time.time() + 60
        while time.time() < deadline and not os.path.exists(trace):
            time.sleep(0.1)
        time.sleep(1.0)
        ranks = [int(x) for x in subprocess.run(["pgrep", "-f", "out " + sig + " "], capture_output=True,
                                                text=True).stdout.split() if int(x) != p.pid]
        if c.check(len(ranks) >= 2, "signal: the ranks are running (%r)" % ranks):
            os.kill(max(ranks), signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    lines = [l for l in err.splitlines() if l.startswith("grainflow:")]
    c.equal(p.returncode, 6, "signal to one rank: mpirun's exit code")
    c.equal(len(lines), 1, "signal to one rank: one message (got %r)" % lines)
    s = gftest.summary(sig)
    stop = s["steps"]
    c.equal(s["status"], "interrupted", "signal: summary.json status")
    c.check(lines and ("at step %d" % stop) in lines[0] and "resume" in lines[0], "signal: the message says where")
    c.check(("checkpoint-%012d.gfc" % stop) in gftest.checkpoints(sig), "signal: the checkpoint of the stop step")
    rc, _, err = mpirun(3, [a.grainflow, "resume", sig, "--steps", "300", "--quiet"])
    straight = os.path.join(a.work, "signal-straight")
    gftest.run(a.grainflow, ["run"] + base + ["--out", straight, "--steps", str(stop + 300)])
    if c.equal(rc, 0, "signal: np 3 resume: exit code (%s)" % err.strip()[-300:]):
        got, want = gftest.summary(sig)["state_hash"], gftest.summary(straight)["state_hash"]
        print("signal: stopped at step %d, resumed by 3 ranks for 300: %s (straight serial %s)" % (stop, got, want),
              flush=True)
        c.equal(got, want, "signal: stopped, resumed: the straight run's state_hash")
    # A run-time guard on any rank (tests/reliability/runtime_guards.py G3: an overlap beyond
    # simulation.max_overlap) stops every rank at the serial run's step: exit 3, one line naming
    # the rank and the cause.
    gcfg = os.path.join(a.work, "guard.toml")
    with open(gcfg, "w") as f:
        f.write("[simulation]\nsteps = 2000\ntrace_every = 1\nallow_large_dt = true\nmax_overlap = 0.001\n"
                "dt_fraction = 0.02\n[particles]\ncount = 100\nseed = 3\n[box]\nwidth = 20.0\nheight = 40.0\n"
                "[output]\ncheckpoint_every = 10\nvtk = false\n")
    rc, _, err = gftest.run(a.grainflow, ["run", gcfg, "--out", os.path.join(a.work, "guard-serial"), "--quiet"])
    serial_line = [l for l in err.splitlines() if l.startswith("grainflow:")]
    c.equal(rc, 3, "guard: the serial run's exit code")
    rc, _, err = mpirun(2, [a.grainflow, "run", gcfg, "--out", os.path.join(a.work, "guard-np2"), "--quiet"])
    lines = [l for l in err.splitlines() if l.startswith("grainflow:")]
    c.equal(rc, 3, "guard under mpirun: exit code")
    c.equal(len(lines), 1, "guard under mpirun: one message (got %r)" % lines)
    step = re.search(r"step \d+:", serial_line[0]).group(0) if serial_line else "?"
    c.check(lines and re.match(r"^grainflow: rank \d: " + step + " an overlap exceeds simulation\.max_overlap", lines[0]),
            "guard under mpirun: the rank, the serial run's %s and the cause (%r)" % (step, lines))
    # A bad input: one line, from rank 0, exit 2, nothing written.
    bad = os.path.join(a.work, "bad")
    rc, _, err = mpirun(3, [a.grainflow, "run", os.path.join(a.source, "samples", "brazil_nut.toml"), "--set",
                            "particles.count=-5", "--out", bad])
    lines = [l for l in err.splitlines() if l.startswith("grainflow:")]
    c.equal(rc, 2, "bad input under mpirun: exit code")
    c.equal(len(lines), 1, "bad input under mpirun: one message (got %r)" % lines)
    c.check(lines and "particles.count" in lines[0] and "-5" in lines[0], "the message names the key and the value")
    c.check(not os.path.exists(os.path.join(bad, "summary.json")), "bad input: nothing written")
    c.finish()


if __name__ == "__main__":
    main()
