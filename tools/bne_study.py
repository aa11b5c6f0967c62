#!/usr/bin/env python3
"""Run the Brazil-nut study: seeds x Gammas for frictional and frictionless side walls, then the figures.

    tools/bne_study.py STUDY_DIR --grainflow BUILD/grainflow --config samples/brazil_nut.toml
        [--seeds 5] [--gammas 0.85,1.0,1.1,1.2,1.3,1.4,1.5] [--kn 1000] [--cycles 60] [--jobs 2]
        [--walls frictional,frictionless] [--set SECTION.KEY=VALUE ...] [--no-plots] [--dry-run]

One tools/sweep.py sweep per wall type, in STUDY_DIR/kn<KN>_<walls>/, with the axes
shaking.gamma = GAMMAS and particles.seed = 1..SEEDS and the fixed overrides output.vtk=false
and simulation.steps = start_steps + CYCLES x period_steps; frictionless adds
walls.left.friction=0 and walls.right.friction=0 (the floor keeps its friction), frictional
keeps the config's walls. Extra --set overrides go to every run.

Steps: start_steps is the config's shaking.start_steps; period_steps its shaking.period_steps,
or else shaking.period / dt with dt = dt_fraction x t_c, t_c = pi / sqrt(kn / m_eff) of the two
smallest grains (m_eff = m / 2, m = density pi r^2, r = radius (1 - polydispersity)), which is
2500 for samples/brazil_nut.toml. With --kn different from the config's material.kn, the
runs also get material.kn = KN, material.kt = 0.75 KN, and both step counts are scaled by
sqrt(KN / kn_config) (rounded): dt scales as 1 / sqrt(kn) and the period and settling time stay
the same in time units (shaking.start_steps, and shaking.period_steps if the config gives it,
are overridden with the scaled values).

STUDY_DIR/study.json records {"variants": {name: {"walls", "kn", "dir"}}, "commit" (git
rev-parse HEAD of the source tree, "dirty" if it has changes), "wall_seconds" (this
invocation), "wall_seconds_total", the settings and the status}; it is rewritten after each
sweep. Then tools/plot_bne.py STUDY_DIR --out STUDY_DIR/figures writes the figures and the
tables (with /usr/bin/python3 when it exists: numpy and matplotlib; --no-plots skips it).

Resumable: started again with the same arguments, each sweep skips its finished runs (see
tools/sweep.py). Exit status 0 when every run is ok and the figures are written, 1 when a run
failed or the figures could not be made, 2 on a usage error, 130 when interrupted (SIGINT /
SIGTERM: the running sweep checkpoints its runs; run the same command again to go on).

Standard library only (Python >= 3.11 for tomllib).
"""

import argparse
import datetime
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree

try:
    import tomllib
except ImportError:  # pragma: no cover
    tomllib = None

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.dirname(HERE)
WALLS = ("frictional", "frictionless")
FRICTIONLESS = ["walls.left.friction=0", "walls.right.friction=0"]


def now():
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def git_commit(src):
    try:
        head = subprocess.run(["git", "-C", src, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=30)
        if head.returncode != 0:
            return None, None
        st = subprocess.run(["git", "-C", src, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                            text=True, timeout=30)
        return head.stdout.strip(), bool(st.stdout.strip()) if st.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None, None


def step_counts(cfg, kn):
    """(start_steps, period_steps, scale, overrides) for a study at contact stiffness kn."""
    sh, mat, part, sim = (cfg.get(k) or {} for k in ("shaking", "material", "particles", "simulation"))
    kn_cfg = float(mat.get("kn", 1000.0))
    start = int(sh.get("start_steps", 0) or 0)
    if sh.get("period_steps"):
        period_steps = float(sh["period_steps"])
    else:
        period = sh.get("period")
        if not period:
            raise ValueError("the config has neither shaking.period nor shaking.period_steps")
        r = float(part.get("radius", 1.0)) * (1 - float(part.get("polydispersity", 0.0)))
        m = float(part.get("density", 1.0)) * math.pi * r * r
        t_c = math.pi / math.sqrt(kn_cfg / (m / 2))
        gear = str(sim.get("integrator", "verlet")) == "gear"
        dt = float(sim.get("dt_fraction", 0.005 if gear else 0.1)) * t_c
        period_steps = float(period) / dt
    scale = math.sqrt(kn / kn_cfg)
    overrides = []
    if abs(kn - kn_cfg) > 1e-12 * kn_cfg:
        overrides = [f"material.kn={kn:g}", f"material.kt={0.75 * kn:g}"]
        if start:
            overrides.append(f"shaking.start_steps={round(start * scale)}")
        if sh.get("period_steps"):
            overrides.append(f"shaking.period_steps={round(period_steps * scale)}")
    return round(start * scale), round(period_steps * scale), scale, overrides


def write_study(path, record):
    tmp = f"{path}.tmp.{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study_dir")
    ap.add_argument("--grainflow", required=True, help="the grainflow executable")
    ap.add_argument("--config", required=True, help="the TOML configuration (samples/brazil_nut.toml)")
    ap.add_argument("--seeds", type=int, default=5, help="particles.seed = 1..SEEDS (default 5)")
    ap.add_argument("--gammas", default="0.85,1.0,1.1,1.2,1.3,1.4,1.5", help="comma-separated Gammas")
    ap.add_argument("--kn", type=float, default=1000.0, help="normal contact stiffness (default 1000)")
    ap.add_argument("--cycles", type=int, default=60, help="shaking cycles per run (default 60)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--walls", default="frictional,frictionless", help="wall types to run (default both)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="an extra fixed override for every run")
    ap.add_argument("--no-plots", action="store_true", help="do not run tools/plot_bne.py")
    ap.add_argument("--dry-run", action="store_true", help="print the sweep commands and exit")
    args = ap.parse_args(argv)

    if args.seeds < 1 or args.cycles < 1 or args.jobs < 1:
        ap.error("--seeds, --cycles and --jobs must be >= 1")
    if not (args.kn > 0 and math.isfinite(args.kn)):
        ap.error(f"--kn {args.kn:g}: must be > 0")
    try:
        gammas = [float(g) for g in args.gammas.split(",")]
    except ValueError:
        ap.error(f"--gammas {args.gammas}: expected comma-separated numbers")
    if len(set(gammas)) != len(gammas) or any(not (g > 0 and math.isfinite(g)) for g in gammas):
        ap.error(f"--gammas {args.gammas}: expected distinct positive numbers")
    walls = [w.strip() for w in args.walls.split(",") if w.strip()]
    if not walls or any(w not in WALLS for w in walls) or len(set(walls)) != len(walls):
        ap.error(f"--walls {args.walls}: expected frictional and/or frictionless")
    for o in args.set:
        if "=" not in o or "," in o.partition("=")[2]:
            ap.error(f"--set {o}: expected one SECTION.KEY=VALUE (the study's axes are fixed)")
        if o.partition("=")[0].strip() in ("shaking.gamma", "particles.seed", "simulation.steps"):
            ap.error(f"--set {o}: set by the study itself (use --gammas, --seeds, --cycles)")
    if not os.path.isfile(args.config):
        ap.error(f"--config {args.config}: no such file")
    if not (os.path.isfile(args.grainflow) and os.access(args.grainflow, os.X_OK)):
        ap.error(f"--grainflow {args.grainflow}: not an executable")
    if tomllib is None:
        ap.error("this Python has no tomllib (needs Python >= 3.11)")
    try:
        with open(args.config, "rb") as f:
            cfg = tomllib.load(f)
        start, per, scale, kn_over = step_counts(cfg, args.kn)
    except (OSError, ValueError) as e:  # tomllib.TOMLDecodeError is a ValueError
        ap.error(f"--config {args.config}: {e}")
    steps = start + args.cycles * per

    study = os.path.abspath(args.study_dir)
    sweep_py = os.path.join(HERE, "sweep.py")
    axes = ["--set", "shaking.gamma=" + ",".join(f"{g:g}" if g != round(g, 1) else f"{g:.1f}" for g in gammas),
            "--set", "particles.seed=" + ",".join(str(s) for s in range(1, args.seeds + 1))]
    fixed = ["output.vtk=false", f"simulation.steps={steps}"] + kn_over + list(args.set)
    variants, commands = {}, []
    for w in walls:
        name = f"kn{args.kn:g}_{w}"
        over = fixed + (FRICTIONLESS if w == "frictionless" else [])
        cmd = [sys.executable, sweep_py, "--grainflow", os.path.abspath(args.grainflow), "--config",
               os.path.abspath(args.config), "--out", os.path.join(study, name), "--jobs", str(args.jobs)] + axes
        for o in over:
            cmd += ["--set", o]
        variants[name] = {"walls": w, "kn": args.kn, "dir": name}
        commands.append((name, cmd))
    print(f"bne_study: {len(walls)} x {len(gammas)} Gammas x {args.seeds} seeds = "
          f"{len(walls) * len(gammas) * args.seeds} runs of {steps} steps ({start} settling + {args.cycles} cycles "
          f"of {per}; kn {args.kn:g}, steps scaled x {scale:.4g})", file=sys.stderr)
    if args.dry_run:
        for _, cmd in commands:
            print(" ".join(shlex.quote(a) for a in cmd))
        return 0

    os.makedirs(study, exist_ok=True)
    path = os.path.join(study, "study.json")
    try:
        with open(path, encoding="utf-8") as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = {}
    commit, dirty = git_commit(SRC)
    t0 = time.monotonic()
    record = {
        "variants": variants, "commit": commit, "dirty": dirty, "wall_seconds": 0.0,
        "wall_seconds_total": float(old.get("wall_seconds_total") or 0.0),
        "command": " ".join(shlex.quote(a) for a in [sys.argv[0]] + (argv if argv is not None else sys.argv[1:])),
        "grainflow": os.path.abspath(args.grainflow), "config": os.path.abspath(args.config),
        "gammas": gammas, "seeds": list(range(1, args.seeds + 1)), "cycles": args.cycles, "kn": args.kn,
        "steps": steps, "start_steps": start, "period_steps": per, "fixed": fixed,
        "first_started": old.get("first_started") or now(), "started": now(), "status": "running", "sweeps": {},
    }
    total0 = record["wall_seconds_total"]

    def save(status=None):
        record["wall_seconds"] = round(time.monotonic() - t0, 3)
        record["wall_seconds_total"] = round(total0 + record["wall_seconds"], 3)
        record["updated"] = now()
        if status:
            record["status"] = status
        write_study(path, record)

    save()
    stop = {"sig": None}

    def on_signal(sig, _frame):
        # A terminal's SIGINT reaches the sweep too (same process group); a SIGTERM sent to this
        # process alone is passed on.
        stop["sig"] = sig
        if sig == signal.SIGTERM and proc["p"] is not None and proc["p"].poll() is None:
            try:
                proc["p"].send_signal(signal.SIGTERM)  # sweep.py checkpoints its runs and exits 130
            except OSError:
                pass

    proc = {"p": None}
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    failed = False
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    for name, cmd in commands:
        if stop["sig"]:
            break
        print(f"bne_study: {name}: " + " ".join(shlex.quote(a) for a in cmd), file=sys.stderr, flush=True)
        proc["p"] = subprocess.Popen(cmd, env=env)
        rc = proc["p"].wait()
        record["sweeps"][name] = rc
        save()
        if rc == 130 or stop["sig"]:
            stop["sig"] = stop["sig"] or signal.SIGINT
            break
        if rc != 0:
            failed = True
            print(f"bne_study: {name}: sweep exit {rc} (some runs not ok; the others are used)", file=sys.stderr)
    if stop["sig"]:
        save("interrupted")
        print("bne_study: interrupted; run the same command again to go on", file=sys.stderr)
        return 130
    if not args.no_plots:
        py = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable
        plot = [py, os.path.join(HERE, "plot_bne.py"), study, "--out", os.path.join(study, "figures")]
        print("bne_study: " + " ".join(shlex.quote(a) for a in plot), file=sys.stderr, flush=True)
        rc = subprocess.run(plot, env=env).returncode
        record["plots"] = rc
        if rc != 0:
            failed = True
            print(f"bne_study: plot_bne.py exit {rc}", file=sys.stderr)
    save("failed" if failed else "ok")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
