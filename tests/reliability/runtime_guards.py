"""Run-time guards (rows G.. of docs/bad_inputs.md): a non-finite state, a grain escaping the box
and an overlap beyond simulation.max_overlap stop the run with exit code 3 and one line on stderr
naming the step, the particle(s) and the likely cause, after writing the failing state to
DIR/failed/checkpoint-<step>.gfc. The good checkpoints are kept: `resume` starts from the last
good one (and, with the same settings, fails at the same step again), while the failed state
itself is refused by `resume` when it is not finite.

--integrator selects the integrator (default verlet). Under gear the kernels see the predicted
positions and the corrector moves the grain before the guard reports, so the particle to name
must be recorded by the kernel (it once was not)."""
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

BASE = """[simulation]
steps = 2000
trace_every = 1
allow_large_dt = true
[particles]
count = 100
seed = 3
[box]
width = 20.0
height = 40.0
[output]
checkpoint_every = 1
"""

LINE = (r"^grainflow: step (?P<step>\d+): (?P<what>.*) \(likely cause: [^)]+\)(?P<detail>.*); "
        r"last state in (?P<file>\S+/failed/checkpoint-(?P<fstep>\d+)\.gfc)$")

THREE_D = ["simulation.dimension=3", "box.depth=20.0", "gravity.vector=[0.0,-1.0,0.0]"]

CASES = [
    # id, overrides, pattern of "what" + detail
    # (G1, G2 fail after a few steps, so that the run has good checkpoints to resume from; the
    # others may fail at step 1, before the first checkpoint: resume then says there is nothing
    # to resume. Velocity Verlet's first half kick uses the start forces, so a huge gravity
    # moves the grains in step 1 already.)
    ("G1", ["simulation.dt=10", "gravity.vector=[0.0,-1e14]", "box.bottom=false", "box.left=false", "box.right=false"],
     r"^particle \d+ has a non-finite state$"),
    ("G2", ["simulation.dt=1"], r"^particle \d+ escaped the box through wall 0 at \([^)]*\)$"),
    ("G3", ["simulation.max_overlap=0.001", "output.checkpoint_every=10", "simulation.dt_fraction=0.02"],
     r"^an overlap exceeds simulation\.max_overlap = 0\.001 of a radius: (particles \d+ and \d+ overlap by |particle \d+ "
     r"overlaps wall \d by )[0-9.e-]+$"),
    # Positions overflow to infinity inside a step, before the guard looks: the neighbour search
    # must survive them (it used to fail with an internal error, exit 1).
    ("G4", ["simulation.dt=10", "gravity.vector=[0.0,-1e300]", "box.bottom=false", "box.left=false", "box.right=false"],
     r"^particle \d+ has a non-finite state$"),
    # The same guards in 3D (spheres in a box 20 deep).
    ("G5", THREE_D + ["simulation.dt=5"], r"^particle \d+ escaped the box through wall \d at \([^)]*\)$"),
    ("G6", THREE_D + ["simulation.max_overlap=0.001", "output.checkpoint_every=10", "simulation.dt_fraction=0.02"],
     r"^an overlap exceeds simulation\.max_overlap = 0\.001 of a radius: (particles \d+ and \d+ overlap by |particle \d+ "
     r"overlaps wall \d by )[0-9.e-]+$"),
    ("G7", THREE_D + ["simulation.dt=10", "gravity.vector=[0.0,-1e300,0.0]", "box.bottom=false", "box.left=false",
                      "box.right=false", "box.back=false", "box.front=false"],
     r"^particle \d+ has a non-finite state$"),
]


def sets(overrides):
    out = []
    for o in overrides:
        out += ["--set", o]
    return out


def one(a, c, cid, overrides, pattern):
    case_dir = os.path.join(a.work, cid)
    os.makedirs(case_dir)
    cfg = os.path.join(case_dir, "guard.toml")
    with open(cfg, "w") as f:
        f.write(BASE)
    out = os.path.join(case_dir, "out")
    rc, _, err = gftest.run(a.grainflow, ["run", cfg, "--out", out, "--quiet", "--integrator", a.integrator] + sets(overrides))
    c.equal(rc, 3, cid + ": exit code (stderr %r)" % err)
    lines = gftest.stderr_lines(err)
    c.equal(len(lines), 1, cid + ": lines on stderr %r" % lines)
    m = re.match(LINE, lines[0]) if lines else None
    if not c.check(m is not None, cid + ": message %r" % (lines[:1],)):
        return
    step = int(m.group("step"))
    c.check(re.match(pattern, m.group("what") + m.group("detail")) is not None,
            cid + ": %r does not match %r" % (m.group("what") + m.group("detail"), pattern))
    c.equal(int(m.group("fstep")), step, cid + ": the failed state is of the failing step")
    c.check(os.path.isfile(m.group("file")), cid + ": " + m.group("file") + " exists")
    good = gftest.checkpoints(out)
    c.check((bool(good) or step == 1) and all(gftest.checkpoint_step(n) < step for n in good),
            cid + ": the run directory keeps only good checkpoints, before step %d: %s" % (step, good))
    s = gftest.summary(out)
    c.check(s["status"].startswith("failed: step %d: " % step), cid + ": summary status %r" % s["status"])
    gftest.check_trace(c, os.path.join(out, "trace.csv"), 0, step - 1)
    rc, _, err2 = gftest.run(a.grainflow, ["resume", out, "--quiet"])
    if step == 1:  # failed before its first checkpoint: nothing to resume
        c.equal(rc, 5, cid + ": resume of a run that failed at step 1: exit code")
        c.check("nothing to resume" in err2, cid + ": resume says there is nothing to resume: %r" % err2)
    else:  # resume takes the last good checkpoint and meets the same failure at the same step
        c.equal(rc, 3, cid + ": resume after the failure: exit code")
        m2 = re.match(LINE, err2.strip())
        c.check(m2 is not None and int(m2.group("step")) == step, cid + ": resume fails at the same step: %r" % err2)
    if cid in ("G1", "G4", "G7"):
        rc, _, err3 = gftest.run(a.grainflow, ["resume", os.path.join(out, "failed"), "--quiet"])
        c.equal(rc, 5, cid + ": resume of the non-finite failed state is refused")
        c.check("has a non-finite state" in err3, cid + ": message %r" % err3)


def main():
    a = gftest.parse_args(__doc__, [("--integrator", "gear or verlet", "verlet")])
    c = gftest.Checker("runtime_guards")
    for case in CASES:
        one(a, c, *case)
    rows = gftest.doc_rows(a.source, "G")
    c.equal(sorted(rows), sorted(k[0] for k in CASES), "G rows of docs/bad_inputs.md")
    c.check(all(v == 3 for v in rows.values()), "G rows have exit code 3")
    c.finish()


if __name__ == "__main__":
    main()
