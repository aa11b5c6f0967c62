#!/usr/bin/env python3
"""Run a parameter sweep of grainflow: the Cartesian product of comma-separated --set values.

    tools/sweep.py --grainflow BUILD/grainflow --config samples/brazil_nut.toml --out DIR \\
        --set shaking.gamma=0.85,1.0,1.5 --set walls.friction=0.5,0 \\
        --set simulation.steps=58000 --set output.vtk=false --jobs 2

Every --set with more than one value (split at commas outside brackets and quotes) is an axis
of the sweep; a --set with one value is a fixed override given to every run. Each run writes
DIR/<name>/ (the name is made of the swept values, e.g. gamma-1.5_friction-0.5) through
`grainflow run CONFIG --out DIR/<name> --set ... --quiet`, its stdout and stderr go to
DIR/<name>/log.txt, and its parameters to DIR/<name>/sweep_params.json.

DIR/manifest.json and DIR/manifest.csv list every run: parameters, seed, grainflow version,
status, exit code, wall seconds and results (final intruder_height, state_hash, ...). Both
are rewritten atomically whenever a run starts or finishes.

Started again with the same command, the sweep skips the runs whose summary.json says
status "ok" and whose sweep_params.json matches (same config file content, same overrides),
and runs the others again from scratch. SIGINT / SIGTERM stop the running grainflow
processes (they write a checkpoint and exit 6); the sweep records them as interrupted and
exits 130. If the sweep itself is killed, its grainflow children get SIGTERM (Linux
PR_SET_PDEATHSIG). The exit status is 0 when every run is ok, 1 when any run failed (the
others are still run), 2 on a usage error, 130 when interrupted.

Standard library only.
"""

import argparse
import csv
import datetime
import hashlib
import io
import itertools
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time

from run_files import read_json

try:
    import tomllib  # Python >= 3.11
except ImportError:  # pragma: no cover
    tomllib = None

MANIFEST_VERSION = 1


def split_values(text):
    """Split a --set value at commas that are not inside [], {}, or quotes."""
    out, cur, depth, quote = [], [], 0, None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_sets(items):
    """--set KEY=V1,V2 items -> (axes [(key, [values])], fixed [(key, value)]), in order given."""
    axes, fixed, seen = [], [], set()
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set '{item}': expected section.key=value[,value...]")
        key, _, value = item.partition("=")
        key = key.strip()
        # section.key, the section possibly dotted (walls.left.friction), as grainflow's --set takes it
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+", key):
            raise ValueError(f"--set '{item}': expected section.key=value[,value...]")
        if key in seen:
            raise ValueError(f"--set {key} given twice")
        seen.add(key)
        values = split_values(value)
        if any(v == "" for v in values):
            raise ValueError(f"--set '{item}': empty value")
        if len(values) != len(set(values)):
            raise ValueError(f"--set '{item}': repeated value")
        if len(values) == 1:
            fixed.append((key, values[0]))
        else:
            axes.append((key, values))
    return axes, fixed


def typed(value):
    """A --set value as JSON would hold it: int, float, bool, or the string itself."""
    v = value.strip()
    if v in ("true", "false"):
        return v == "true"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        pass
    if len(v) >= 2 and v[0] == v[-1] and v[0] in "\"'":
        return v[1:-1]
    return v


def short_names(keys):
    """The part after the last dot, unless two keys share it (then section_key)."""
    tails = [k.rsplit(".", 1)[1] for k in keys]
    return {k: (t if tails.count(t) == 1 else k.replace(".", "_")) for k, t in zip(keys, tails)}


def safe(text):
    return re.sub(r"[^A-Za-z0-9.+-]+", "", str(text).replace("\"", "").replace("'", "")) or "x"


def run_name(keys, values, names):
    if not keys:
        return "run"
    return "_".join(f"{names[k]}-{safe(v)}" for k, v in zip(keys, values))


def write_atomically(path, text):
    tmp = f"{path}.tmp.{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:  # make the rename durable too
        fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def config_seed(config_text, overrides):
    for key, value in overrides:
        if key == "particles.seed":
            return typed(value)
    if tomllib is not None:
        try:
            return tomllib.loads(config_text).get("particles", {}).get("seed", 1)
        except Exception:  # noqa: BLE001 - grainflow will report a bad config
            pass
    m = re.search(r"^\s*seed\s*=\s*(\d+)", config_text, re.M)
    return int(m.group(1)) if m else 1  # grainflow's default seed


def now():
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def set_pdeathsig():
    """In the child: get SIGTERM when the sweep dies (Linux), so no run is orphaned."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - best effort
        pass


class Sweep:
    def __init__(self, args, axes, fixed):
        self.args = args
        self.out = os.path.abspath(args.out)
        self.grainflow = os.path.abspath(args.grainflow)
        self.config = os.path.abspath(args.config)
        with open(self.config, encoding="utf-8") as f:
            self.config_text = f.read()
        self.config_sha = hashlib.sha256(self.config_text.encode()).hexdigest()
        self.axes, self.fixed = axes, fixed
        keys = [k for k, _ in axes]
        names = short_names(keys)
        self.runs = []
        for combo in itertools.product(*[vals for _, vals in axes]):
            swept = list(zip(keys, combo))
            overrides = swept + fixed
            name = run_name(keys, combo, names)
            self.runs.append({
                "name": name,
                "dir": name,
                "parameters": {k: typed(v) for k, v in swept},
                "fixed": {k: typed(v) for k, v in fixed},
                "overrides": [f"{k}={v}" for k, v in overrides],
                "seed": config_seed(self.config_text, overrides),
                "grainflow_version": None,
                "status": "pending",
                "exit_code": None,
                "wall_seconds": None,
                "started": None,
                "finished": None,
                "results": {},
            })
        if len({r["name"] for r in self.runs}) != len(self.runs):
            raise ValueError("two runs would get the same directory name; use distinct values")
        self.version = self._binary_version()
        self.stop_signal = None

    def _binary_version(self):
        try:
            out = subprocess.run([self.grainflow, "--version"], capture_output=True, text=True, timeout=30)
            m = re.search(r"grainflow\s+(\S+)", out.stdout)
            return m.group(1) if m else None
        except (OSError, subprocess.SubprocessError):
            return None

    # -- per-run files --------------------------------------------------------------------
    def run_dir(self, run):
        return os.path.join(self.out, run["dir"])

    def params_record(self, run):
        return {
            "config": self.config,
            "config_sha256": self.config_sha,
            "overrides": run["overrides"],
        }

    def command(self, run):
        cmd = [self.grainflow, "run", self.config, "--out", self.run_dir(run)]
        for o in run["overrides"]:
            cmd += ["--set", o]
        return cmd + ["--quiet"]

    def is_done(self, run):
        d = self.run_dir(run)
        summary = read_json(os.path.join(d, "summary.json"))
        params = read_json(os.path.join(d, "sweep_params.json"))
        if not summary or summary.get("status") != "ok" or not params:
            return False
        want = self.params_record(run)
        return all(params.get(k) == v for k, v in want.items())

    def collect(self, run):
        """Fill version and results from DIR/<run>/summary.json (if any)."""
        summary = read_json(os.path.join(self.run_dir(run), "summary.json"))
        if not summary:
            run["grainflow_version"] = run["grainflow_version"] or self.version
            return None
        run["grainflow_version"] = summary.get("grainflow_version", self.version)
        run["results"] = {
            "intruder_height": summary.get("intruder_height"),
            "state_hash": summary.get("state_hash"),
            "grainflow_commit": summary.get("grainflow_commit"),  # the binary's source commit
            "steps": summary.get("steps"),
            "simulated_time": summary.get("simulated_time"),
            "particles": summary.get("particles"),
            "dt": summary.get("dt"),
            "period": (summary.get("shaking") or {}).get("period"),
            "gamma": (summary.get("shaking") or {}).get("gamma"),
            "engine_wall_seconds": summary.get("wall_seconds"),
            "summary_status": summary.get("status"),
        }
        return summary

    # -- manifest -------------------------------------------------------------------------
    def write_manifest(self):
        manifest = {
            "manifest_version": MANIFEST_VERSION,
            "sweep": {
                "command": " ".join(shlex.quote(a) for a in [sys.argv[0]] + sys.argv[1:]),
                "grainflow": self.grainflow,
                "grainflow_version": self.version,
                "config": self.config,
                "config_sha256": self.config_sha,
                "axes": {k: [typed(v) for v in vals] for k, vals in self.axes},
                "fixed": {k: typed(v) for k, v in self.fixed},
                "jobs": self.args.jobs,
                "first_started": self.first_started,  # of the first invocation in this directory
                "started": self.started,  # of this invocation
                "updated": now(),
                "wall_seconds": round(time.monotonic() - self.t0, 3),  # of this invocation
            },
            "runs": self.runs,
        }
        write_atomically(os.path.join(self.out, "manifest.json"), json.dumps(manifest, indent=2) + "\n")
        keys = [k for k, _ in self.axes]
        cols = ["name"] + keys + ["seed", "grainflow_version", "status", "exit_code", "wall_seconds",
                                  "intruder_height", "state_hash", "steps", "simulated_time"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for r in self.runs:
            res = r["results"] or {}
            w.writerow([r["name"]] + [r["parameters"][k] for k in keys] +
                       [r["seed"], r["grainflow_version"], r["status"], r["exit_code"], r["wall_seconds"],
                        res.get("intruder_height"), res.get("state_hash"), res.get("steps"),
                        res.get("simulated_time")])
        write_atomically(os.path.join(self.out, "manifest.csv"), buf.getvalue())

    # -- running --------------------------------------------------------------------------
    def log(self, msg):
        if not self.args.quiet:
            print(f"sweep: {msg}", file=sys.stderr, flush=True)

    def start(self, run):
        d = self.run_dir(run)
        if os.path.isdir(d):
            if os.listdir(d) and not os.path.isfile(os.path.join(d, "sweep_params.json")):
                raise RuntimeError(f"{d} exists and is not a sweep run directory (no sweep_params.json); "
                                   "move it away or use another --out")
            shutil.rmtree(d)  # a failed or stale attempt: start from scratch
        os.makedirs(d)
        write_atomically(os.path.join(d, "sweep_params.json"), json.dumps(self.params_record(run), indent=2) + "\n")
        logf = open(os.path.join(d, "log.txt"), "w", encoding="utf-8")
        cmd = self.command(run)
        logf.write("$ " + " ".join(shlex.quote(a) for a in cmd) + "\n")
        logf.flush()
        proc = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=set_pdeathsig)
        run.update(status="running", exit_code=None, wall_seconds=None, started=now(), finished=None, results={})
        run.pop("error", None)
        return {"run": run, "proc": proc, "log": logf, "t0": time.monotonic()}

    def finish(self, job, rc):
        run = job["run"]
        job["log"].close()
        run["exit_code"] = rc
        run["wall_seconds"] = round(time.monotonic() - job["t0"], 3)
        run["finished"] = now()
        summary = self.collect(run)
        if rc == 0 and summary and summary.get("status") == "ok":
            run["status"] = "ok"
        elif rc == 6 or (rc is not None and rc < 0) or self.stop_signal:
            run["status"] = "interrupted"
        else:
            run["status"] = "failed"
        if run["status"] != "ok":
            run["error"] = self.last_error(job)
        self.log(f"{run['name']}: {run['status']} (exit {rc}, {run['wall_seconds']:.1f} s)"
                 + (f", intruder_height {run['results'].get('intruder_height'):.3f}"
                    if run["results"].get("intruder_height") is not None else ""))

    def last_error(self, job):
        try:
            with open(os.path.join(self.run_dir(job["run"]), "log.txt"), encoding="utf-8", errors="replace") as f:
                lines = [ln.strip() for ln in f if ln.strip() and not ln.startswith("$ ")]
            return lines[-1] if lines else ""
        except OSError:
            return ""

    def on_signal(self, sig, _frame):
        self.stop_signal = sig
        for job in self.running:
            if job["proc"].poll() is None:
                try:
                    job["proc"].send_signal(signal.SIGTERM)
                except OSError:
                    pass

    def execute(self):
        os.makedirs(self.out, exist_ok=True)
        self.t0 = time.monotonic()
        self.started = now()
        old = read_json(os.path.join(self.out, "manifest.json"))
        self.first_started = (old or {}).get("sweep", {}).get("first_started") or \
            (old or {}).get("sweep", {}).get("started") or self.started
        todo = []
        for run in self.runs:
            if self.is_done(run):
                self.collect(run)
                run["status"] = "ok"
                prev = next((r for r in (old or {}).get("runs", []) if r.get("name") == run["name"]), None)
                if prev:  # keep the timing of the run that produced the result
                    for k in ("exit_code", "wall_seconds", "started", "finished"):
                        run[k] = prev.get(k)
                run["skipped"] = True
                self.log(f"{run['name']}: already done, skipped")
            else:
                todo.append(run)
        self.running = []
        signal.signal(signal.SIGINT, self.on_signal)
        signal.signal(signal.SIGTERM, self.on_signal)
        self.write_manifest()
        self.log(f"{len(self.runs)} runs, {len(todo)} to do, {self.args.jobs} at a time, in {self.out}")
        queue = list(todo)
        while queue or self.running:
            while queue and len(self.running) < self.args.jobs and not self.stop_signal:
                run = queue.pop(0)
                run.pop("skipped", None)
                try:
                    self.running.append(self.start(run))
                except (OSError, RuntimeError) as e:
                    run.update(status="failed", exit_code=None, error=str(e), finished=now())
                    self.log(f"{run['name']}: failed to start: {e}")
                    self.write_manifest()
                    continue
                self.log(f"{run['name']}: started")
                self.write_manifest()
            if self.stop_signal and queue:
                for run in queue:
                    run["status"] = "not started"
                queue = []
            time.sleep(0.2)
            for job in list(self.running):
                rc = job["proc"].poll()
                if rc is not None:
                    self.running.remove(job)
                    self.finish(job, rc)
                    self.write_manifest()
        self.write_manifest()
        bad = [r["name"] for r in self.runs if r["status"] != "ok"]
        wall = time.monotonic() - self.t0
        if self.stop_signal:
            self.log(f"interrupted after {wall:.1f} s; run the same command again to finish")
            return 130
        if bad:
            self.log(f"{len(bad)} of {len(self.runs)} runs not ok: {', '.join(bad)} ({wall:.1f} s)")
            return 1
        self.log(f"all {len(self.runs)} runs ok ({wall:.1f} s)")
        return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grainflow", required=True, help="the grainflow executable")
    ap.add_argument("--config", required=True, help="the TOML configuration every run starts from")
    ap.add_argument("--out", required=True, help="the sweep directory")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=V1[,V2...]",
                    help="an override; several comma-separated values make it an axis of the sweep")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    try:
        axes, fixed = parse_sets(args.set)
    except ValueError as e:
        ap.error(str(e))
    if not os.path.isfile(args.config):
        ap.error(f"--config {args.config}: no such file")
    if not (os.path.isfile(args.grainflow) and os.access(args.grainflow, os.X_OK)):
        ap.error(f"--grainflow {args.grainflow}: not an executable")
    try:
        sweep = Sweep(args, axes, fixed)
    except ValueError as e:
        ap.error(str(e))
    if args.dry_run:
        for run in sweep.runs:
            print(" ".join(shlex.quote(a) for a in sweep.command(run)))
        return 0
    return sweep.execute()


if __name__ == "__main__":
    sys.exit(main())
