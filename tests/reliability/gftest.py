"""Helpers shared by the reliability scripts (Python standard library only).

Each script is run by ctest as
    /usr/bin/python3 SCRIPT.py --grainflow BIN --source SRC_DIR --work WORK_DIR
and exits 0 (pass), 1 (a check failed: every failure is printed) or 77 (skipped).
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

SKIP = 77


def parse_args(description, flags=()):
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--grainflow", required=True, help="path of the grainflow binary")
    ap.add_argument("--source", required=True, help="source tree (for samples/)")
    ap.add_argument("--work", required=True, help="scratch directory (emptied first)")
    for name, text, default in flags:
        ap.add_argument(name, default=default, help=text)
    a = ap.parse_args()
    if os.path.exists(a.work):
        shutil.rmtree(a.work)
    os.makedirs(a.work)
    return a


class Checker:
    """Collects failures instead of stopping at the first, prints a closing line, exits."""

    def __init__(self, name):
        self.name = name
        self.failures = []
        self.passed = 0

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
            print("FAIL: " + what, flush=True)
        return ok

    def equal(self, got, want, what):
        return self.check(got == want, "%s: got %r, want %r" % (what, got, want))

    def finish(self):
        print("%s: %d passed, %d failed" % (self.name, self.passed, len(self.failures)), flush=True)
        sys.exit(1 if self.failures else 0)


def run(binary, args, timeout=240, env=None):
    """Runs grainflow with args; returns (exit code, stdout, stderr)."""
    e = dict(os.environ)
    e.setdefault("OMP_WAIT_POLICY", "passive")
    if env:
        e.update(env)
    p = subprocess.run([binary] + args, capture_output=True, text=True, timeout=timeout, env=e,
                       stdin=subprocess.DEVNULL)
    return p.returncode, p.stdout, p.stderr


def stderr_lines(err):
    return [l for l in err.split("\n") if l != ""]


def summary(run_dir):
    with open(os.path.join(run_dir, "summary.json")) as f:
        return json.load(f)


def trace_rows_text(path):
    """trace.csv without its first line, the run id ("# grainflow run_id ..."), which differs
    between two runs that are otherwise bit for bit the same; and that run id."""
    with open(path) as f:
        text = f.read()
    if text.startswith("# grainflow run_id "):
        first, _, rest = text.partition("\n")
        return rest, first[len("# grainflow run_id "):]
    return text, None


def read_trace(path):
    """(header columns, rows as lists of strings, problems found)."""
    problems = []
    with open(path, newline="") as f:
        text = f.read()
    if text and not text.endswith("\n"):
        problems.append("%s: the last line has no newline (partial row)" % path)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    # The first line names the run: "# grainflow run_id <16 hex digits>".
    if lines and lines[0].startswith("#"):
        if not re.match(r"^# grainflow run_id [0-9a-f]{16}$", lines[0]):
            problems.append("%s:1: bad run id line %r" % (path, lines[0]))
        lines = lines[1:]
    if not lines:
        return [], [], [path + ": empty"]
    header = lines[0].split(",")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            problems.append("%s:%d: %d columns, header has %d" % (path, k, len(cells), len(header)))
            continue
        rows.append(cells)
    return header, rows, problems


def check_trace(c, path, first_step=0, last_step=None):
    """Complete rows, steps strictly increasing (no duplicates); returns the steps."""
    header, rows, problems = read_trace(path)
    for p in problems:
        c.check(False, p)
    c.check(bool(header) and header[0] == "step", path + ": header starts with 'step'")
    steps = []
    for r in rows:
        try:
            steps.append(int(r[0]))
        except ValueError:
            c.check(False, "%s: bad step %r" % (path, r[0]))
    c.check(all(b > a for a, b in zip(steps, steps[1:])), path + ": steps strictly increasing, no duplicates")
    if steps:
        c.equal(steps[0], first_step, path + ": first step")
        if last_step is not None:
            c.equal(steps[-1], last_step, path + ": last step")
    else:
        c.check(False, path + ": no rows")
    return steps


def pvd_frames(path):
    """[(time, file)] of a .pvd; raises on XML that does not parse."""
    root = ET.parse(path).getroot()
    coll = root.find("Collection")
    if root.tag != "VTKFile" or coll is None:
        raise ValueError(path + ": not a VTK Collection")
    return [(float(d.get("timestep")), d.get("file")) for d in coll.findall("DataSet")]


def check_pvd(c, path, min_frames=1):
    """Parses as XML, lists only existing files, times strictly increasing; returns the frames."""
    try:
        frames = pvd_frames(path)
    except Exception as e:  # noqa: BLE001 - any parse problem is a failure
        c.check(False, "%s does not parse: %s" % (path, e))
        return []
    base = os.path.dirname(path)
    missing = [f for _, f in frames if not os.path.isfile(os.path.join(base, f))]
    c.check(not missing, "%s lists missing files %s" % (path, missing[:3]))
    times = [t for t, _ in frames]
    c.check(all(b > a for a, b in zip(times, times[1:])), path + ": frame times strictly increasing")
    c.check(len(frames) >= min_frames, "%s: %d frames, want >= %d" % (path, len(frames), min_frames))
    return frames


def checkpoints(run_dir):
    if not os.path.isdir(run_dir):
        return []
    return sorted(n for n in os.listdir(run_dir) if n.startswith("checkpoint-") and n.endswith(".gfc"))


def checkpoint_step(name):
    return int(name[len("checkpoint-"):-len(".gfc")])


def doc_rows(source, prefix):
    """{id: exit code} of the table rows of docs/bad_inputs.md whose id starts with prefix."""
    rows = {}
    with open(os.path.join(source, "docs", "bad_inputs.md")) as f:
        for line in f:
            m = re.match(r"^\|\s*(%s\d+)\s*\|.*\|\s*(\d)\s*\|\s*$" % prefix, line)
            if m:
                rows[m.group(1)] = int(m.group(2))
    return rows


# The small dense system of the restart tests: samples/brazil_nut.toml cut down to 300 grains in
# a 30 wide box, grains thrown in with random velocities, shaking from step 300 with a period of
# 1000 steps, frames every 250 steps, checkpoints every 400.
def small_bnut_3d(source, integrator="verlet", backend="serial"):
    """The 3D sample cut down: 600 spheres in a 16 x 12 box, shaken every 1000 steps."""
    args = [os.path.join(source, "samples", "brazil_nut_3d.toml"),
            "--set", "particles.count=600", "--set", "box.width=16", "--set", "box.depth=12",
            "--set", "particles.intruder_factor=2.5", "--set", "particles.velocity_spread=0.5",
            "--set", "shaking.start_steps=300", "--set", "shaking.period=0", "--set", "shaking.period_steps=1000",
            "--set", "simulation.trace_every=100", "--set", "output.every=250", "--set", "output.checkpoint_every=400",
            "--integrator", integrator, "--backend", backend, "--threads", "2"]
    if integrator == "gear":
        args += ["--set", "simulation.dt_fraction=0.005"]
    return args


def small_bnut(source, integrator="verlet", backend="serial"):
    args = [os.path.join(source, "samples", "brazil_nut.toml"),
            "--set", "particles.count=300", "--set", "box.width=30",
            "--set", "particles.velocity_spread=1.0",
            "--set", "shaking.start_steps=300", "--set", "shaking.period=0", "--set", "shaking.period_steps=1000",
            "--set", "simulation.trace_every=100", "--set", "output.every=250", "--set", "output.checkpoint_every=400",
            "--set", "observe.convection_every=20",
            "--integrator", integrator, "--backend", backend, "--threads", "2"]
    if integrator == "gear":
        args += ["--set", "simulation.dt_fraction=0.005"]  # the sample's t_c/10 is for Verlet
    return args
