"""What every benchmark part shares: logging, list options, number formatting, the machine/build/
load header of every table, CSV and Markdown writing, timed pinned runs (run_timed) and the run
Context (binary, engine defaults, cache and output directories)."""

import csv
import datetime
import hashlib
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import time

from .engine import EngineDefaults, EngineError

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # tools/
SRC = os.path.dirname(HERE)                                          # the source tree

DETECTORS = ("all-pairs", "verlet-list", "cells")
STAGES = ("predict", "detect", "forces", "correct", "neighbours")
VARIANTS = ("tbb:auto", "tbb:simple", "tbb:static", "tbb:affinity", "openmp:static", "openmp:dynamic", "openmp:guided")

# The benchmarks' own sizes and step counts (the command line's defaults).
PROFILE_GRAINS = (1000, 10000, 100000)           # profile, and the profile part of all
SCALING_GRAINS = (100, 1000, 10000)              # scaling
ALL_SCALING_GRAINS = (100, 1000, 10000, 100000)  # the scaling part of all
PEER_GRAINS = (10000,)                           # peer
ALL_PEER_GRAINS = (10000, 100000)                # the peer part of all
MEMORY_GRAINS = (1000000,)                       # memory, and the memory part of all
LARGE_GRAINS = 1000000                           # all --large adds it to the profile and scaling parts
BED_GRAINS = (10000,)                            # bed
PROFILE_STEPS = 1000                             # profile, peer, and all's --steps
SCALING_STEPS = 200                              # scaling, and all's --scaling-steps


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def die(msg):
    log("bench: " + msg)
    sys.exit(2)


def int_list(s):
    out = []
    for part in s.split(","):
        part = part.strip()
        if not part:
            continue
        if ".." in part:
            a, b = part.split("..")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(float(part)))
    return out


def str_list(s):
    return [p.strip() for p in s.split(",") if p.strip()]


def join_ints(values):
    return ",".join(str(v) for v in values)


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, int):
        return str(v)
    if v == 0:
        return "0"
    if abs(v) >= 1e5 or abs(v) < 1e-3:
        return "%.*e" % (digits - 1, v)
    return "%.*g" % (digits, v)


# --------------------------------------------------------------------------------------------
# Machine, build and load: the header of every table.

def find_grainflow(explicit):
    cands = [explicit] if explicit else []
    if os.environ.get("GRAINFLOW"):
        cands.append(os.environ["GRAINFLOW"])
    cands += ["/tmp/build-bench/grainflow", os.path.join(SRC, "build", "grainflow")]
    for c in cands:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return os.path.abspath(c)
    die("no grainflow binary (give --grainflow PATH or set GRAINFLOW); build it with\n"
        "  cmake -S . -B /tmp/build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release && ninja -C /tmp/build-bench grainflow")


def sh(cmd, default=""):
    try:
        return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return default


def core_round_trip(grainflow):
    """The core-to-core round trip in ns (tools/core_latency.cpp, built beside grainflow), or None.

    The 2-thread results on this shared VM follow where the host puts the two vCPUs, which this
    number shows and the load average does not (docs/performance.md, session 12)."""
    for d in (os.path.dirname(os.path.abspath(grainflow)), os.path.join(SRC, "build")):
        exe = os.path.join(d, "grainflow_core_latency")
        if os.access(exe, os.X_OK):
            out = sh([exe])
            try:
                return int(out.strip())
            except ValueError:
                return None
    return None


def machine_info(grainflow, peer=None):
    info = {"grainflow_path": grainflow}
    lscpu = sh(["lscpu"])
    kv = {}
    for line in lscpu.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            kv[k.strip()] = v.strip()
    info["cpu"] = kv.get("Model name", platform.processor() or "?")
    info["cpus"] = kv.get("CPU(s)", str(os.cpu_count()))
    info["cores_per_socket"] = kv.get("Core(s) per socket", "?")
    info["threads_per_core"] = kv.get("Thread(s) per core", "?")
    info["sockets"] = kv.get("Socket(s)", "?")
    try:
        info["allowed_cpus"] = len(os.sched_getaffinity(0))
    except AttributeError:
        info["allowed_cpus"] = os.cpu_count()
    mem = ""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal"):
                    mem = "%.1f GiB" % (int(line.split()[1]) / 1048576.0)
    except OSError:
        pass
    info["memory"] = mem
    info["kernel"] = platform.release()
    build = os.path.dirname(grainflow)
    cache = {}
    try:
        with open(os.path.join(build, "CMakeCache.txt")) as f:
            for line in f:
                m = re.match(r"^([A-Za-z_0-9]+):[A-Z]+=(.*)$", line.rstrip("\n"))
                if m:
                    cache[m.group(1)] = m.group(2)
    except OSError:
        pass
    cxx = cache.get("CMAKE_CXX_COMPILER", "c++")
    info["compiler"] = sh([cxx, "--version"]).splitlines()[0] if sh([cxx, "--version"]) else cxx
    flags = ""
    try:
        with open(os.path.join(build, "build.ninja")) as f:
            text = f.read()
        m = re.search(r"build CMakeFiles/grainflow_engine\.dir/engine/sim/simulation\.cpp\.o:.*?\n(?:  .*\n)*?  FLAGS = (.*)\n", text)
        if m:
            flags = m.group(1).strip()
    except OSError:
        pass
    if not flags:  # the Makefile generator: the engine target's flags.make
        try:
            with open(os.path.join(build, "CMakeFiles", "grainflow_engine.dir", "flags.make")) as f:
                m = re.search(r"^CXX_FLAGS = (.*)$", f.read(), re.M)
            if m:
                flags = m.group(1).strip()
        except OSError:
            pass
    if not flags:
        flags = (cache.get("CMAKE_CXX_FLAGS", "") + " " + cache.get("CMAKE_CXX_FLAGS_" + cache.get("CMAKE_BUILD_TYPE", "RELEASE").upper(), "")).strip()
    info["build_type"] = cache.get("CMAKE_BUILD_TYPE", "?")
    info["flags"] = flags
    try:
        with open(grainflow, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()[:12]
        built = datetime.datetime.fromtimestamp(os.path.getmtime(grainflow), datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        info["binary"] = "%s (built %s, sha256 %s)" % (grainflow, built, digest)
    except OSError:
        info["binary"] = grainflow
    info["version"] = sh([grainflow, "--version"]).replace("grainflow", "").strip()
    commit = sh(["git", "-C", SRC, "rev-parse", "--short", "HEAD"])
    dirty = sh(["git", "-C", SRC, "status", "--porcelain", "--untracked-files=no"])
    info["commit"] = (commit + ("+dirty" if dirty else "")) if commit else "?"
    tbb = sh(["dpkg-query", "-W", "-f=${Version}", "libtbb12"])
    info["tbb"] = tbb or "?"
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    info["load_start"] = "%.2f %.2f %.2f" % os.getloadavg()
    info["uptime_start"] = sh(["uptime"])
    info["core_rtt_start"] = core_round_trip(grainflow)
    if peer:
        info["lammps"] = peer
    return info


def header_lines(info, title, extra=()):
    info["load_end"] = "%.2f %.2f %.2f" % os.getloadavg()
    out = ["# " + title, ""]
    rows = [
        ("machine", "%s, %s CPU(s) (%s socket(s) x %s core(s) x %s thread(s)), %s allowed, %s RAM, Linux %s" % (
            info["cpu"], info["cpus"], info["sockets"], info["cores_per_socket"], info["threads_per_core"],
            info["allowed_cpus"], info["memory"], info["kernel"])),
        ("compiler", info["compiler"]),
        ("flags", "%s (CMAKE_BUILD_TYPE=%s)" % (info["flags"], info["build_type"])),
        ("grainflow", "%s, source tree at commit %s when measured, binary %s; oneTBB %s" % (
            info["version"], info["commit"], info["binary"], info["tbb"])),
        ("date", info["date"]),
        ("load (1/5/15 min)", "%s at start, %s at end (`uptime`: %s)" % (info["load_start"], info["load_end"], info["uptime_start"])),
    ]
    if info.get("core_rtt_start") is not None:
        end = core_round_trip(info["grainflow_path"])
        rows.append(("core-to-core round trip", "%s ns at start, %s ns at end (tools/core_latency.cpp: two threads "
                     "on CPUs 0 and 1 handing one cache line back and forth)" % (info["core_rtt_start"], end)))
    if info.get("lammps"):
        rows.append(("LAMMPS", info["lammps"]))
    if info.get("rebuild_every"):
        rows.append(("neighbour rebuilds", "forced every %d steps (--rebuild-every), besides the skin/2 criterion"
                     % info["rebuild_every"]))
    rows += list(extra)
    for k, v in rows:
        out.append("- **%s**: %s" % (k, v))
    out.append("")
    return out


def csv_comment_header(info):
    info["load_end"] = "%.2f %.2f %.2f" % os.getloadavg()
    keys = ("cpu", "cpus", "allowed_cpus", "compiler", "flags", "version", "commit", "binary", "date", "load_start", "load_end")
    return ["# %s: %s" % (k, info.get(k, "")) for k in keys] + ["# " + info["step_note"]]


def write_csv(path, info, fields, rows):
    with open(path, "w", newline="") as f:
        for line in csv_comment_header(info):
            f.write(line + "\n")
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fields})


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def write_md(path, lines):
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


# --------------------------------------------------------------------------------------------
# Running things.

def cpus_for(threads):
    try:
        allowed = sorted(os.sched_getaffinity(0))
    except AttributeError:
        allowed = list(range(os.cpu_count() or 1))
    if threads >= len(allowed):
        return allowed
    return allowed[:threads]


def run_timed(cmd, threads, pin, log_path, env=None, timeout=None):
    """Runs cmd pinned to the first `threads` CPUs; returns (exit code, wall s, cpu s, maxrss KiB)."""
    full = list(cmd)
    if pin and shutil.which("taskset"):
        full = ["taskset", "-c", ",".join(str(c) for c in cpus_for(threads))] + full
    e = dict(os.environ)
    e.update(env or {})
    t0 = time.perf_counter()
    with open(log_path, "w") as lf:
        p = subprocess.Popen(full, stdout=lf, stderr=subprocess.STDOUT, env=e)
        deadline = None if not timeout else t0 + timeout
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if deadline and time.perf_counter() > deadline:
                p.kill()
                pid, status, ru = os.wait4(p.pid, 0)
                break
            time.sleep(0.01)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status) if hasattr(os, "waitstatus_to_exitcode") else (status >> 8)
    return p.returncode, wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss


def tail(path, n=5):
    try:
        with open(path) as f:
            return "".join(f.readlines()[-n:])
    except OSError:
        return ""


class Context:
    """One invocation: the options, the grainflow binary and its defaults, the directories."""

    def __init__(self, args):
        self.args = args
        self.grainflow = find_grainflow(args.grainflow)
        try:
            self.eng = EngineDefaults(self.grainflow)
        except EngineError as e:
            die(str(e))
        self.cache = os.path.abspath(args.cache or os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "grainflow-bench"))
        os.makedirs(self.cache, exist_ok=True)
        self.out = os.path.abspath(args.out) if getattr(args, "out", None) else None
        if self.out:
            os.makedirs(self.out, exist_ok=True)
            self.work = os.path.join(self.out, "runs")
        else:
            self.work = os.path.join(self.cache, "runs")
        os.makedirs(self.work, exist_ok=True)
        self.pin = not args.no_pin
        self.counter = 0
        self.info = None

    def run_dir(self, tag):
        self.counter += 1
        d = os.path.join(self.work, "%04d-%s" % (self.counter, re.sub(r"[^A-Za-z0-9_.-]+", "_", tag)))
        os.makedirs(d, exist_ok=True)
        return d
