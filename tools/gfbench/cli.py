"""The command line of tools/bench.py: its options, the defaults of each subcommand and the
dispatch to the subcommand modules; main(argv) is what tools/bench.py calls."""

import argparse
import shutil

from .beds import cmd_bed
from .brazil import cmd_brazil
from .common import (BED_GRAINS, DETECTORS, MEMORY_GRAINS, PEER_GRAINS, PROFILE_GRAINS, PROFILE_STEPS, SCALING_GRAINS,
                     SCALING_STEPS, VARIANTS, Context, cpus_for, die, join_ints, machine_info)
from .engine import step_note
from .hertz import cmd_peer_hertz
from .memory import cmd_memory
from .peer import cmd_peer
from .profile import cmd_profile
from .scaling import cmd_scaling
from .shaken import cmd_shaken
from .targets import cmd_all

HELP = """grainflow benchmarks (issue 6): the paper's profile tables (Tables 1-3), its scaling figures
(Figures 3-4), a peer comparison with LAMMPS, memory and the Brazil-nut overhead.

  tools/bench.py profile --grains 1000,10000,100000 --steps 1000 --out DIR
  tools/bench.py scaling --grains 100,1000,10000 --threads 1,2 --steps 200 --out DIR   # + the shaken sample
  tools/bench.py peer --grains 10000 --steps 1000 --threads 1 --peer lammps --out DIR
  tools/bench.py peer --law hertz --grains 10000,100000 --threads 1,2 --out DIR   # Hertz-Mindlin
  tools/bench.py memory --grains 1000000 --steps 100 --out DIR
  tools/bench.py brazil --steps 13000 --out DIR
  tools/bench.py shaken --steps 5000 --threads 1,2 --repeats 5 --out DIR   # the shaken sample vs its LAMMPS twin
  tools/bench.py all --out DIR            # everything above at sizes that finish here
  tools/bench.py bed --grains 100000      # only make (and cache) the settled bed

Every measurement: one short warm-up run per configuration, then --repeats timed runs
interleaved across the configurations being compared (so a change of machine load hits all of
them alike), the median and the min..max spread; each run pinned with taskset to the first
`threads` CPUs. grainflow's time is the step loop (summary.json `wall_seconds`, set-up and the
first neighbour build excluded), LAMMPS's is its "Loop time" (likewise).

The bed: a dense polydisperse (radii 1 +- 5 %) bed of disks settled under gravity in a box with
an open top, generated once with `grainflow run` (velocity Verlet at its default step t_c/10,
settled until the kinetic energy per grain is below 1e-3 m g r) and cached; large beds are made
by tiling a settled 100-row tile side by side, re-sorting the ids into the row-major order the
generator would give, and relaxing the seams. The benchmark runs use grainflow's defaults, read
from `grainflow config --defaults` (material, grain radius and density, lattice gap, gravity,
integrator and step, neighbour skin): now the Gear predictor-corrector at dt = t_c/200 (Gear
gains energy at t_c/10 in a critically damped dense bed and the bed explodes).

Only the standard library is used here; the plots are drawn by tools/bench_plot.py, run with
/usr/bin/python3 (Debian's, which has matplotlib) when it is there.
"""


def main(argv=None):
    p = argparse.ArgumentParser(prog="bench.py", description=HELP.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=HELP.split("\n\n", 1)[1])
    p.add_argument("command", choices=["profile", "scaling", "peer", "memory", "brazil", "shaken", "all", "bed"])
    p.add_argument("--out", help="output directory (CSV, Markdown, PNG)")
    p.add_argument("--grains", help="comma list of grain counts (all: the profile's)")
    p.add_argument("--steps", type=int, help="steps per timed run (profile/peer 1000, scaling 200, memory 100)")
    p.add_argument("--threads", help="comma list or range 1..N of thread counts (default 1..nproc; peer: 1)")
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--variants", default=",".join(VARIANTS), help="backend:partitioner|schedule list for scaling")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=1, help="warm-up runs (of at most 100 steps) per configuration")
    p.add_argument("--peer", choices=["lammps", "none"], default="lammps")
    p.add_argument("--peer-backend", default="tbb", choices=["tbb", "openmp"])
    p.add_argument("--peer-partitioner", default="auto")
    p.add_argument("--law", choices=["linear", "hertz"], default="linear",
                   help="peer: linear (grainflow's default law vs gran/hooke/history: peer.md) or hertz (Hertz-Mindlin vs "
                        "gran/hertz/history and pair granular, with the linear law on the same bed: peer_hertz.md; "
                        "threads default 1,2)")
    p.add_argument("--integrator", choices=["gear", "verlet"],
                   help="peer --law hertz: grainflow's integrator (default: grainflow's, Gear); verlet is LAMMPS's "
                        "(fix nve/sphere), run at the default Gear step so that dt is unchanged")
    p.add_argument("--no-validate", action="store_true", help="peer --law hertz: skip the traced validation runs")
    p.add_argument("--no-timing", action="store_true", help="shaken: only the traced validation runs")
    p.add_argument("--diagnose", action="store_true", help="shaken: also validate with parts of the friction off")
    p.add_argument("--ensemble", type=int, default=0, metavar="K",
                   help="shaken: also validate from K other pours (particles.seed = 1..K): the second cycle's means "
                        "with their spread and standard error")
    p.add_argument("--all-pairs-max", type=int, default=10000, help="profile: largest N for all-pairs")
    p.add_argument("--verlet-list-max", type=int, default=100000, help="profile: largest N for verlet-list (O(N^2) build)")
    p.add_argument("--scaling-all-pairs-max", type=int, default=1000)
    p.add_argument("--scaling-verlet-list-max", type=int, default=10000)
    p.add_argument("--rebuild-every", type=int, default=0, help="force a neighbour rebuild every K steps (0: on skin/2)")
    p.add_argument("--scaling-grains", help="all: grain counts of the scaling part (default 100..100000)")
    p.add_argument("--scaling-steps", type=int, help="all: steps of the scaling runs (default 200)")
    p.add_argument("--scaling-min-particle-steps", type=float, default=2e7,
                   help="scaling: at least this many particle-steps per run (more steps for small N; not for all-pairs)")
    p.add_argument("--no-shaken", action="store_true",
                   help="scaling (and all): skip the shaken Brazil-nut sample's curve (samples/brazil_nut.toml)")
    p.add_argument("--shaken-steps", type=int, default=2000,
                   help="scaling: shaken steps per run of the shaken sample, from its settled bed")
    p.add_argument("--peer-grains", help="all: grain counts of the peer part (default 10000,100000)")
    p.add_argument("--memory-grains", help="all: grain counts of the memory part (default 1000000)")
    p.add_argument("--memory-steps", type=int, default=100)
    p.add_argument("--brazil-steps", type=int, default=13000, help="brazil: steps (8000 settling + 2 shaking cycles)")
    p.add_argument("--reuse", action="store_true", help="all: keep the parts whose CSV is already in OUT")
    p.add_argument("--large", action="store_true", help="all: add 10^6 grains to the profile and scaling parts")
    p.add_argument("--grainflow", help="grainflow binary (default $GRAINFLOW, /tmp/build-bench/grainflow, build/grainflow)")
    p.add_argument("--cache", help="bed cache directory (default ~/.cache/grainflow-bench)")
    p.add_argument("--no-pin", action="store_true", help="do not pin with taskset")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--keep-runs", action="store_true", help="keep every run directory under OUT/runs")
    p.add_argument("--long-run", type=float, default=120.0,
                   help="a configuration whose warm-up predicts a run longer than this (s) is measured once (0: never)")
    p.add_argument("--timeout", type=float, default=None, help="seconds before a run is killed")
    a = p.parse_args(argv)
    if a.command != "bed" and not a.out:
        die("--out DIR is required")
    ctx = Context(a)
    ctx.info = machine_info(ctx.grainflow)
    ctx.info["rebuild_every"] = a.rebuild_every
    ctx.info["step_note"] = step_note(ctx.eng)
    if a.integrator and a.integrator != ctx.eng.integrator:
        ctx.info["step_note"] = ("integrator: %s (--integrator; grainflow's default is %s) at grainflow's default step "
                                 "dt = t_c/%g (simulation.dt_fraction = %g), so the same dt as the default's." % (
                                     a.integrator, ctx.eng.integrator_name, 1.0 / ctx.eng.dt_fraction,
                                     ctx.eng.dt_fraction))
    if a.command == "profile":
        a.grains = a.grains or join_ints(PROFILE_GRAINS)
        a.steps = a.steps or PROFILE_STEPS
        cmd_profile(ctx)
    elif a.command == "scaling":
        a.grains = a.grains or join_ints(SCALING_GRAINS)
        a.threads = a.threads or "1..%d" % len(cpus_for(1024))
        a.steps = a.steps or SCALING_STEPS
        cmd_scaling(ctx)
    elif a.command == "peer" and a.law == "hertz":
        a.grains = a.grains or join_ints(PEER_GRAINS)
        a.threads = a.threads or "1,2"
        a.steps = a.steps or PROFILE_STEPS
        cmd_peer_hertz(ctx)
    elif a.command == "peer":
        a.grains = a.grains or join_ints(PEER_GRAINS)
        a.threads = a.threads or "1"
        a.steps = a.steps or PROFILE_STEPS
        cmd_peer(ctx)
    elif a.command == "memory":
        a.grains = a.grains or join_ints(MEMORY_GRAINS)
        a.steps = a.steps or a.memory_steps
        cmd_memory(ctx)
    elif a.command == "brazil":
        a.brazil_steps = a.steps or a.brazil_steps
        cmd_brazil(ctx)
    elif a.command == "shaken":
        cmd_shaken(ctx)
    elif a.command == "bed":
        a.grains = a.grains or join_ints(BED_GRAINS)
        cmd_bed(ctx)
    else:
        cmd_all(ctx)
    if not a.keep_runs and ctx.out:
        shutil.rmtree(ctx.work, ignore_errors=True)
    return 0
