"""grainflow's own defaults, read from the engine (`grainflow config --defaults`, TOML on stdout)
instead of copied into the benchmarks: engine_defaults() runs and parses it once per binary, and
EngineDefaults names the values the benchmarks use (material, grains, gravity, step, skin)."""

import os
import subprocess
import tomllib

_DEFAULTS = {}  # binary path -> parsed `grainflow config --defaults`

INTEGRATOR_NAMES = {"gear": "Gear predictor-corrector", "verlet": "velocity Verlet"}


class EngineError(Exception):
    """grainflow did not give its defaults (too old a binary, or unreadable output)."""


def engine_defaults(grainflow):
    """The complete default configuration of this grainflow binary, {section: {key: value}}, as
    printed by `grainflow config --defaults`; run once per binary. Raises EngineError."""
    key = os.path.abspath(grainflow)
    if key in _DEFAULTS:
        return _DEFAULTS[key]
    cmd = [grainflow, "config", "--defaults"]
    try:
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as e:
        raise EngineError("cannot run `%s`: %s" % (" ".join(cmd), e))
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or ["exit code %d" % r.returncode])[-1]
        raise EngineError("`%s` failed (%s): the benchmarks take grainflow's defaults from this command, "
                          "which this binary lacks; rebuild grainflow from this source tree" % (" ".join(cmd), why))
    try:
        table = tomllib.loads(r.stdout)
    except tomllib.TOMLDecodeError as e:
        raise EngineError("`%s` printed no valid TOML: %s" % (" ".join(cmd), e))
    _DEFAULTS[key] = table
    return table


class EngineDefaults:
    """The engine defaults the benchmarks rely on, by name (every one must be in the TOML)."""

    def __init__(self, grainflow):
        self.grainflow = grainflow
        self.table = engine_defaults(grainflow)
        self.radius = self.get("particles.radius")        # mean grain radius (the length unit)
        self.density = self.get("particles.density")      # per area: m = rho pi r^2
        self.gap = self.get("particles.gap")              # lattice spacing = 2 r_max (1 + gap)
        self.kn = self.get("material.kn")
        self.kt = self.get("material.kt")
        self.damping = self.get("material.damping")       # normal damping ratio zeta (1: critical)
        self.friction = self.get("material.friction")
        self.wall_friction = self.get("walls.friction")
        self.gravity = self.get("gravity.vector")
        self.integrator = self.get("simulation.integrator")
        self.dt_fraction = self.get("simulation.dt_fraction")  # of the integrator above
        self.skin_fraction = self.get("neighbours.skin_fraction")  # skin unset: this x mean radius

    def get(self, dotted):
        section, key = dotted.split(".", 1)
        try:
            return self.table[section][key]
        except (KeyError, TypeError):
            raise EngineError("`%s config --defaults` has no key %s" % (self.grainflow, dotted))

    @property
    def skin(self):
        """The engine's default skin at the nominal mean radius: given to grainflow explicitly, so
        that its LAMMPS twin gets the same number (the engine would take the bed's mean radius)."""
        return self.skin_fraction * self.radius

    @property
    def g(self):
        return (self.gravity[0] ** 2 + self.gravity[1] ** 2) ** 0.5

    @property
    def integrator_name(self):
        return INTEGRATOR_NAMES.get(self.integrator, self.integrator)


def step_note(eng):
    """The integrator and step of the benchmark runs (every table and CSV header says it)."""
    note = "integrator: %s (grainflow's default) at its default step dt = t_c/%g (simulation.dt_fraction = %g)" % (
        eng.integrator_name, 1.0 / eng.dt_fraction, eng.dt_fraction)
    if eng.integrator == "gear":
        note += "; at t_c/10 Gear gains energy in this critically damped dense bed and the bed explodes"
    return note + "."
