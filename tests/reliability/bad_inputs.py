"""The bad-input catalogue of docs/bad_inputs.md, row by row (ids B..): each bad input must give
its exit code and exactly one line on stderr naming what is wrong and where, and an input error
must leave no output directory behind. Also checks that every B row of the document has a case
here and that the exit codes agree."""
import os
import re
import shutil
import time
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gftest  # noqa: E402

BASE = """[simulation]
steps = 20
trace_every = 10
[particles]
count = 50
[box]
width = 20.0
height = 40.0
[output]
checkpoint_every = 10
"""

# A bed of three grains for the CSV cases.
CSV_OK = "x,y,radius\n3,3,1\n6,3,1\n9,3,1\n"


class Case:
    def __init__(self, cid, code, pattern, args=None, toml=None, csv=None, files=None, out_must_not_exist=None,
                 extra=None, lines=1):
        self.cid, self.code, self.pattern = cid, code, pattern
        self.args = args or []        # after "run CONFIG --out OUT" (or the whole line, see below)
        self.toml = toml              # config text (default BASE)
        self.csv = csv                # text of beds.csv, referenced by particles.file
        self.files = files or {}      # more files: name -> bytes
        self.out_must_not_exist = code == 2 if out_must_not_exist is None else out_must_not_exist
        self.extra = extra            # callable(checker, case_dir) for special set-ups / checks
        self.lines = lines


def cases():
    c = []
    add = c.append
    # --- configuration --------------------------------------------------------------------
    add(Case("B01", 2, r"^grainflow: \S+/bad\.toml:1:12: malformed TOML: .*expected '\]'", toml="[simulation\nsteps = 1\n"))
    add(Case("B02", 2, r"^grainflow: \S+/bad\.toml:3:\d+: malformed TOML: .*redefine existing integer 'steps'",
             toml="[simulation]\nsteps = 5\nsteps = 6\n"))
    add(Case("B03", 2, r"^grainflow: \S+/bad\.toml:3:\d+: malformed TOML: .*invalid utf-8",
             toml=BASE.replace("steps = 20", 'steps = 20\nintegrator = "\xff\xfe"').encode("latin-1")))
    add(Case("B04", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.stepz' = 10: unknown key \(did you mean simulation\.steps\?\)$",
             toml=BASE.replace("steps = 20", "steps = 20\nstepz = 10")))
    add(Case("B05", 2, r"^grainflow: \S+/bad\.toml: unknown section \[simulatoin\] \(did you mean simulation\?\)$", toml=BASE + "[simulatoin]\nsteps = 1\n"))
    add(Case("B06", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.steps' = \"ten\": must be an integer$",
             toml=BASE.replace("steps = 20", 'steps = "ten"')))
    add(Case("B07", 2, r"^grainflow: \S+/bad\.toml: key 'box\.top' = 1: must be true or false$", toml=BASE.replace("height = 40.0", "height = 40.0\ntop = 1")))
    add(Case("B08", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.integrator' = \"euler\": must be one of gear, verlet$",
             toml=BASE.replace("steps = 20", 'steps = 20\nintegrator = "euler"')))
    add(Case("B09", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.radius' = -1: must be > 0$",
             toml=BASE.replace("count = 50", "count = 50\nradius = -1.0")))
    add(Case("B10", 2, r"^grainflow: \S+/bad\.toml: key 'material\.kn' = 0: must be > 0$", toml=BASE + "[material]\nkn = 0.0\n"))
    add(Case("B11", 2, r"^grainflow: \S+/bad\.toml: key 'material\.kt' = -1: must be >= 0$", toml=BASE + "[material]\nkt = -1\n"))
    add(Case("B12", 2, r"^grainflow: \S+/bad\.toml: key 'material\.friction' = -0\.1: must be >= 0$",
             toml=BASE + "[material]\nfriction = -0.1\n"))
    add(Case("B13", 2, r"^grainflow: \S+/bad\.toml: key 'material\.damping' = -1: must be >= 0$",
             toml=BASE + "[material]\ndamping = -1.0\n"))
    add(Case("B14", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dt' = 0: must be > 0$",
             toml=BASE.replace("steps = 20", "steps = 20\ndt = 0.0")))
    add(Case("B15", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dt' = -0\.001: must be > 0$",
             toml=BASE.replace("steps = 20", "steps = 20\ndt = -0.001")))
    add(Case("B16", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dt' = nan: must be finite$",
             toml=BASE.replace("steps = 20", "steps = 20\ndt = nan")))
    add(Case("B17", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.polydispersity' = 1: must be < 1$",
             toml=BASE.replace("count = 50", "count = 50\npolydispersity = 1.0")))
    add(Case("B18", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.count' = 0: must be >= 1 \(or give particles\.file\)$",
             toml=BASE.replace("count = 50", "count = 0")))
    add(Case("B19", 2, r"^grainflow: \S+/bad\.toml: key 'shaking\.gamma' = -1\.5: must be >= 0$",
             toml=BASE + "[shaking]\ngamma = -1.5\nperiod = 10.0\n"))
    add(Case("B20", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dt' = 0\.02: above the stability limit t_c/5 = 0\.014\d* "
             r"of the stiffest contact \(set simulation\.allow_large_dt = true to run anyway\)$",
             toml=BASE.replace("steps = 20", "steps = 20\ndt = 0.02")))
    add(Case("B56", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dt_fraction' = 0\.5 \(dt = 0\.035\d*\): above the stability "
             r"limit t_c/5 = 0\.014\d* of the stiffest contact \(set simulation\.allow_large_dt = true to run anyway\)$",
             toml=BASE.replace("steps = 20", "steps = 20\ndt_fraction = 0.5")))
    add(Case("B21", 0, None, toml=BASE.replace("steps = 20", "steps = 20\ndt = 0.02\nallow_large_dt = true"),
             args=["--quiet"], lines=0, out_must_not_exist=False))
    add(Case("B22", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.count' = 1000: only 171 grains fit in the box "
             r"\(box\.height = 40, box\.top = true\)$",
             toml=BASE.replace("count = 50", "count = 1000").replace("height = 40.0", "height = 40.0\ntop = true")))
    add(Case("B23", 2, r"^grainflow: --set material\.kn=-1: key 'material\.kn' = -1: must be > 0$", args=["--set", "material.kn=-1"]))
    add(Case("B24", 2, r"^grainflow: --set 'material\.kn': expected section\.key=value$", args=["--set", "material.kn"]))
    add(Case("B25", 2, r"^grainflow: --set particles\.layout=\"x\\ny\": key 'particles\.layout' = \"x\\ny\": must be one of lattice, random, poured$",
             args=["--set", 'particles.layout="x\\ny"']))
    add(Case("B26", 2, r"^grainflow: \S+/missing\.toml: cannot open config file$", extra="missing-config"))
    add(Case("B27", 2, r"^grainflow: unknown option '--frobnicate' \(see grainflow run --help\)$", args=["--frobnicate"]))
    add(Case("B28", 2, r"^grainflow: --threads 0: key 'parallel\.threads' = 0: must be in 1\.\.1024$",
             args=["--threads", "0"]))
    add(Case("B29", 2, r"^grainflow: \S+/bad\.toml:12:2: non-ASCII character in a quoted key$",
             toml=BASE + '[particles]\n"\u00ed" = 1\n'))
    # --- particle files -------------------------------------------------------------------
    add(Case("B30", 2, r"^grainflow: \S+/beds\.csv: particle 1 at \(-5, 3\) radius 1 is outside the box "
             r"\(box\.width = 20, box\.height = 40\)$", csv="x,y,radius\n3,3,1\n-5,3,1\n"))
    add(Case("B31", 2, r"^grainflow: \S+/beds\.csv: particles 0 and 1 overlap by 1\.5 at start \(more than "
             r"particles\.max_start_overlap = 0\.25 of a radius\)$", csv="x,y,radius\n3,3,1\n3.5,3,1\n"))
    add(Case("B32", 2, r"^grainflow: \S+/nothere\.csv: cannot open particle file \(key 'particles\.file'\)$",
             csv=None, extra="missing-csv"))
    add(Case("B33", 2, r"^grainflow: \S+/beds\.csv:1: empty particle file \(expected a header x,y,radius\)$", csv=""))
    add(Case("B34", 2, r"^grainflow: \S+/beds\.csv:4: expected 3 columns, found 2 \(truncated row\?\)$",
             csv="x,y,radius\n3,3,1\n6,3,1\n9,3"))
    add(Case("B35", 2, r"^grainflow: \S+/beds\.csv:3: column 'y' has bad value 'nan'$", csv="x,y,radius\n3,3,1\n6,nan,1\n"))
    add(Case("B36", 2, r"^grainflow: \S+/beds\.csv:2: column 'x' has bad value 'three'$", csv="x,y,radius\nthree,3,1\n"))
    add(Case("B37", 2, r"^grainflow: \S+/beds\.csv:1: header lacks column 'radius'$", csv="x,y,r\n3,3,1\n"))
    add(Case("B38", 2, r"^grainflow: \S+/beds\.csv:3: column 'radius' has bad value '-1' \(must be > 0\)$",
             csv="x,y,radius\n3,3,1\n6,3,-1\n"))
    add(Case("B39", 2, r"^grainflow: \S+/beds\.csv: no particles \(only a header\)$", csv="x,y,radius\n"))
    # --- output directory -----------------------------------------------------------------
    add(Case("B40", 4, r"^grainflow: cannot create output directory \S+/afile/out: Not a directory$", extra="out-under-file"))
    # --- checkpoints / resume -----------------------------------------------------------------
    add(Case("B50", 0, r"^grainflow: warning: skipped \S+/checkpoint-000000000020\.gfc: checksum mismatch \(damaged "
             r"checkpoint\); resuming from \S+/checkpoint-000000000010\.gfc$", extra="damage-newest"))
    add(Case("B51", 5, r"^grainflow: no valid checkpoint in \S+/run: \S+/checkpoint-000000000020\.gfc: checksum mismatch "
             r"\(damaged checkpoint\); \S+/checkpoint-000000000010\.gfc: checksum mismatch \(damaged checkpoint\)$",
             extra="damage-both"))
    add(Case("B52", 5, r"^grainflow: no valid checkpoint in \S+/run: \S+/checkpoint-"
             r"000000000020\.gfc: truncated checkpoint; \S+/checkpoint-000000000010\.gfc: not a grainflow checkpoint "
             r"\(bad header\)$", extra="truncate-both"))
    add(Case("B53", 5, r"^grainflow: \S+/empty: no checkpoint to resume from \(set output\.checkpoint_every\)$",
             extra="resume-empty"))
    add(Case("B54", 2, r"^grainflow: --set material\.kn=-1: cannot change material\.kn on resume \(resume may change "
             r"simulation\.steps, simulation\.trace_every, the output cadences and parallel\.\*; start a new run for anything "
             r"else\)$", extra="resume-bad-override"))
    add(Case("B55", 2, r"^grainflow: --set observe\.convection_nx=9: cannot change observe\.convection_nx on resume",
             extra="resume-convection"))
    # --- issue 13: run directories, bounds, exact integers, resume overrides, messages ----------
    add(Case("B57", 2, r"^grainflow: --out \S+/run holds the files of another run \([^()]*checkpoint-000000000010\.gfc, "
             r"checkpoint-000000000020\.gfc, [^()]*\.\.\.\): use --overwrite to replace them, or another --out$", extra="run-into-run"))
    add(Case("B58", 0, None, extra="overwrite", lines=0, args=["--quiet"], out_must_not_exist=False))
    add(Case("B60", 2, r"^grainflow: \S+/run/trace\.csv belongs to run [0-9a-f]{16}, the checkpoint \S+ to run [0-9a-f]{16}: "
             r"two runs are mixed in \S+/run \(start a new run with --overwrite\)$", extra="mixed-trace"))
    add(Case("B61", 0, None, extra="user-checkpoint", lines=0, args=["--quiet"], out_must_not_exist=False))
    add(Case("B62", 0, None, extra="stray-tmp", lines=0, args=["--quiet"], out_must_not_exist=False))
    add(Case("B63", 2, r"^grainflow: \S+/bad\.toml: key 'output\.interval' = 1e-15: shorter than the time step dt = \S+ "
             r"\(for a frame every step use output\.every = 1\)$", toml=BASE + "interval = 1e-15\n", extra="timed"))
    add(Case("B64", 2, r"^grainflow: \S+/bad\.toml: key 'output\.checkpoint_interval' = 1e-300: shorter than the time step",
             toml=BASE.replace("checkpoint_every = 10", "checkpoint_interval = 1e-300"), extra="timed"))
    add(Case("B65", 2, r"^grainflow: /dev/zero: not a regular file \(a config file is a TOML text file\)$", extra="config-dev-zero"))
    add(Case("B66", 2, r"^grainflow: \S+: is a directory, not a config file$", extra="config-dir"))
    add(Case("B67", 2, r"^grainflow: \S+/bad\.toml: the config file is empty \(it needs at least \[particles\] count or file\)$",
             toml=""))
    add(Case("B68", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.count' = 200000000: the run needs about \d+ MiB, more than "
             r"the \d+ MiB of (memory available|--max-memory) \(a smaller run, or --max-memory to set the limit\)$",
             toml=BASE.replace("count = 50", "count = 200000000").replace("height = 40.0", "height = 4e7"), extra="timed"))
    add(Case("B69", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.count' = 50: the run needs about \d+ MiB, more than the 1 MiB "
             r"of --max-memory", args=["--max-memory", "1M"]))
    add(Case("B70", 2, r"^grainflow: --set parallel\.threads=4294967298: key 'parallel\.threads' = 4294967298: must be in 1\.\.1024$",
             args=["--set", "parallel.threads=4294967298"]))
    add(Case("B71", 2, r"^grainflow: \S+/bad\.toml: key 'observe\.convection_nx' = 4294967300: must be in 0\.\.4096$",
             toml=BASE + "[observe]\nconvection_nx = 4294967300\nconvection_ny = 4\n"))
    add(Case("B72", 2, r"^grainflow: --set parallel\.chunk=3000000000: key 'parallel\.chunk' = 3000000000: must be in 0\.\.2147483647$",
             args=["--set", "parallel.chunk=3000000000"]))
    add(Case("B73", 2, r"^grainflow: option --steps: bad value '99999999999999999999' \(a whole number of steps in "
             r"0\.\.9223372036854775807\)$", args=["--steps", "99999999999999999999"]))
    add(Case("B74", 2, r"^grainflow: \S+/bad\.toml: key 'shaking\.gamma' = 1e\+308: gives a shaking amplitude A = inf \(with "
             r"shaking\.period = 10\), not a finite number$", toml=BASE + "[shaking]\ngamma = 1e308\nperiod = 10.0\n"))
    add(Case("B75", 2, r"^grainflow: \S+/bad\.toml: key 'shaking\.period' = 1e-300: the period 1e-300 is shorter than two time "
             r"steps \(dt = \S+\)$", toml=BASE + "[shaking]\ngamma = 1.5\nperiod = 1e-300\n"))
    add(Case("B76", 2, r"^grainflow: \S+/bad\.toml: key 'shaking\.gamma' = 1\.5: gives a shaking amplitude A = inf \(with "
             r"shaking\.period = 1e\+300\), not a finite number$", toml=BASE + "[shaking]\ngamma = 1.5\nperiod = 1e300\n"))
    add(Case("B77", 2, r"^grainflow: --set particles\.count=10: cannot change particles\.count on resume", extra="resume-particles"))
    add(Case("B78", 2, r"^grainflow: option --out \S+: resume continues the run in DIR itself \(grainflow resume DIR\)$",
             extra="resume-out"))
    add(Case("B79", 2, r"^grainflow: --set box\.width=5: cannot change box\.width on resume", extra="resume-box"))
    add(Case("B80", 2, r"^grainflow: \S+/bad\.toml: key 'observe\.convection_ny' = 0: the convection grid needs both "
             r"observe\.convection_nx and observe\.convection_ny \(observe\.convection_nx = 8\)$",
             toml=BASE + "[observe]\nconvection_nx = 8\n"))
    add(Case("B81", 2, r"^grainflow: --threads -1: key 'parallel\.threads' = -1: must be in 1\.\.1024$", args=["--threads", "-1"]))
    add(Case("B82", 2, r"^grainflow: --set unknown\.key=1: unknown section \[unknown\]$", args=["--set", "unknown.key=1"]))
    add(Case("B83", 5, r"^grainflow: \S+/run: the run stopped before its first checkpoint \(trace\.csv reaches step \d+\): "
             r"nothing to resume; run it again \(with --overwrite\), with output\.checkpoint_every or "
             r"output\.checkpoint_interval for checkpoints$", extra="no-checkpoint-yet"))
    add(Case("B84", 0, None, extra="settled-roundtrip", lines=0, out_must_not_exist=False))
    add(Case("B85", 0, None, extra="sample-gear", lines=0, out_must_not_exist=False))
    add(Case("B86", 2, r"^grainflow: \S+/bad\.toml: unknown section \[walls\.botom\] \(did you mean walls\.bottom\?\)$",
             toml=BASE + "[walls.botom]\nfriction = 0.0\n"))
    add(Case("B87", 2, r"^grainflow: \S+/bad\.toml: key 'walls\.bottom\.friction' = -1: must be >= 0$",
             toml=BASE + "[walls.bottom]\nfriction = -1.0\n"))
    add(Case("B88", 2, r"^grainflow: \S+/bad\.toml: key 'observe\.strobe_phase' = 1\.5: must be in \[0, 1\)$",
             toml=BASE + "[observe]\nstrobe_phase = 1.5\n"))
    add(Case("B89", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.count' = 50: only \d+ grains fit in the box when poured "
             r"\(box\.height = 8, box\.top = true\)$",
             toml=BASE.replace("height = 40.0", "height = 8.0\ntop = true").replace("count = 50", "count = 50\nlayout = \"poured\"")))
    add(Case("B90", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.intruder_factor' = 10: the intruder \(radius 10\) is wider "
             r"than the box \(box\.width = 20\)$",
             toml=BASE.replace("count = 50", "count = 50\nlayout = \"poured\"\nintruder_factor = 10.0")))
    # --- 3D (simulation.dimension = 3) ----------------------------------------------------------
    b3 = BASE.replace("steps = 20", "dimension = 3\nsteps = 20").replace("height = 40.0", "height = 40.0\ndepth = 20.0")
    add(Case("B91", 2, r"^grainflow: \S+/beds\.csv:1: column 'z' in a 2D particle file \(columns "
             r"x,y,radius\[,vx,vy,omega\]; a 3D file needs simulation\.dimension = 3\)$",
             csv="x,y,z,radius\n3,3,3,1\n6,3,3,1\n"))
    add(Case("B92", 2, r"^grainflow: \S+/bad\.toml: key 'box\.depth' = \(missing\): a 3D box \(simulation\.dimension = 3\) "
             r"needs its depth along z$", toml=BASE.replace("steps = 20", "dimension = 3\nsteps = 20")))
    add(Case("B93", 2, r"^grainflow: \S+/bad\.toml: key 'gravity\.vector' = \[0, -1\]: must be an array of 3 numbers in 3D "
             r"\(simulation\.dimension = 3\)$", toml=b3 + "[gravity]\nvector = [0, -1]\n"))
    add(Case("B94", 2, r"^grainflow: \S+/bad\.toml: key 'box\.depth' = 10: a key of 3D boxes only \(set "
             r"simulation\.dimension = 3\)$", toml=BASE.replace("height = 40.0", "height = 40.0\ndepth = 10")))
    add(Case("B95", 2, r"^grainflow: \S+/beds\.csv:1: header lacks column 'z' \(simulation\.dimension = 3: spheres need "
             r"x,y,z,radius\)$", toml=b3, csv=CSV_OK))
    add(Case("B96", 2, r"^grainflow: \S+/bad\.toml: key 'simulation\.dimension' = 4: must be in 2\.\.3$",
             toml=BASE.replace("steps = 20", "dimension = 4\nsteps = 20")))
    # --- several materials (issue 16) ----------------------------------------------------------
    mats = BASE + "[materials.steel]\nkn = 2000.0\n"
    add(Case("B97", 2, r"^grainflow: \S+/bad\.toml: key 'particles\.intruder_material' = \"stel\": no such material "
             r"\(did you mean steel\?\)$", toml=mats.replace("[particles]", '[particles]\nintruder_material = "stel"')))
    add(Case("B98", 2, r"^grainflow: \S+/bad\.toml: key 'material\.mixing' = \"none\": materials 'grain' and 'steel' "
             r"have no pair law: add \[pairs\.grain\.steel\] \(or material\.mixing = \"harmonic\"\)$",
             toml=mats + '[material]\nmixing = "none"\n'))
    add(Case("B99", 2, r"^grainflow: \S+/bad\.toml: key 'pairs\.grain\.stone' = \[pairs\.grain\.stone\]: no such "
             r"material or wall \(materials: grain, steel\)$", toml=mats + "[pairs.grain.stone]\nkn = 1.0\n"))
    # A particle file whose bytes are mostly a long comment: the memory estimate counts its lines
    # (4 grains, 64 MiB), not its size over the shortest row (the old estimate: 100 kB / 8 bytes =
    # 12800 grains, 73 MiB, refused by --max-memory 70M). Runs, exit 0.
    add(Case("B102", 0, None, csv="# " + "x" * 100000 + "\n" + CSV_OK, args=["--max-memory", "70M", "--quiet"],
             lines=0, out_must_not_exist=False))
    add(Case("B103", 2, r"^grainflow: /dev/zero: not a regular file \(key 'particles\.file': a particle file is a CSV text "
             r"file\)$", toml=BASE.replace("count = 50", 'file = "/dev/zero"')))
    add(Case("B100", 2, r"^grainflow: \S+/beds\.csv:3: column 'material' has bad value 'iron' \(the configuration's "
             r"materials: grain, steel\)$", toml=mats, csv="x,y,radius,material\n3,3,1,grain\n6,3,1,iron\n"))
    add(Case("B101", 2, r"^grainflow: \S+/bad\.toml: key 'materials\.iron\.law' = \"hertz\": every grain contact has "
             r"the law material\.law; a material sets the law's parameters only$",
             toml=mats + '[materials.iron]\nlaw = "hertz"\n'))
    return c


def write(path, data):
    with open(path, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def tree(path):
    """{relative path: bytes} of a directory."""
    out = {}
    for root, _, files in os.walk(path):
        for n in files:
            p = os.path.join(root, n)
            with open(p, "rb") as f:
                out[os.path.relpath(p, path)] = f.read()
    return out


def make_run(binary, case_dir):
    """A finished run with checkpoints at steps 10 and 20."""
    run_dir = os.path.join(case_dir, "run")
    cfg = os.path.join(case_dir, "bad.toml")
    write(cfg, BASE)
    rc, _, err = gftest.run(binary, ["run", cfg, "--out", run_dir, "--quiet"])
    assert rc == 0, err
    names = gftest.checkpoints(run_dir)
    assert names == ["checkpoint-000000000010.gfc", "checkpoint-000000000020.gfc"], names
    return run_dir, [os.path.join(run_dir, n) for n in names]


def flip(path, where=0.5):
    with open(path, "r+b") as f:
        data = bytearray(f.read())
        k = int(len(data) * where)
        data[k] ^= 0x40
        f.seek(0)
        f.write(data)


def run_case(a, c, case):
    case_dir = os.path.join(a.work, case.cid)
    os.makedirs(case_dir)
    out = os.path.join(case_dir, "out")
    cfg = os.path.join(case_dir, "bad.toml")
    toml = BASE if case.toml is None else case.toml
    if case.csv is not None or case.extra == "missing-csv":
        csv = os.path.join(case_dir, "beds.csv" if case.extra != "missing-csv" else "nothere.csv")
        if case.csv is not None:
            write(csv, case.csv)
        toml = toml.replace("count = 50", 'file = "%s"' % csv)
    write(cfg, toml)
    argv = ["run", cfg, "--out", out] + case.args
    before = None
    if case.extra == "missing-config":
        argv = ["run", os.path.join(case_dir, "missing.toml"), "--out", out]
    elif case.extra == "out-under-file":
        write(os.path.join(case_dir, "afile"), "I am a file\n")
        out = os.path.join(case_dir, "afile", "out")
        argv = ["run", cfg, "--out", out]
    elif case.extra in ("damage-newest", "damage-both", "truncate-both", "resume-bad-override", "resume-convection"):
        run_dir, (older, newer) = make_run(a.grainflow, case_dir)
        if case.extra == "damage-newest":
            flip(newer)
        elif case.extra == "damage-both":
            flip(newer)
            flip(older, 0.3)
        elif case.extra == "truncate-both":
            with open(newer, "r+b") as f:
                f.truncate(os.path.getsize(newer) - 100)
            with open(older, "r+b") as f:
                f.truncate(10)
        before = tree(run_dir)
        argv = ["resume", run_dir]
        if case.extra == "resume-bad-override":
            argv += ["--set", "material.kn=-1"]
        if case.extra == "resume-convection":
            argv += ["--set", "observe.convection_nx=9", "--set", "observe.convection_ny=3"]
        if case.extra == "damage-newest":
            argv += ["--steps", "5"]
        out = None
    elif case.extra == "resume-empty":
        os.makedirs(os.path.join(case_dir, "empty"))
        argv = ["resume", os.path.join(case_dir, "empty")]
        out = None
    elif case.extra in ("run-into-run", "overwrite", "user-checkpoint"):
        run_dir, (older, newer) = make_run(a.grainflow, case_dir)
        old_id = gftest.summary(run_dir)["run_id"]
        if case.extra == "user-checkpoint":
            write(os.path.join(run_dir, "checkpoint-mybackup.gfc"), open(older, "rb").read())
            argv = ["resume", run_dir, "--steps", "30", "--quiet"]
        else:
            before = tree(run_dir) if case.extra == "run-into-run" else None
            argv = ["run", cfg, "--out", run_dir] + (["--overwrite", "--quiet"] if case.extra == "overwrite" else [])
        out = None
    elif case.extra == "mixed-trace":
        run_dir, _ = make_run(a.grainflow, case_dir)
        trace = os.path.join(run_dir, "trace.csv")
        text = open(trace).read().split("\n", 1)
        write(trace, "# grainflow run_id 0123456789abcdef\n" + text[1])
        before = tree(run_dir)
        argv = ["resume", run_dir, "--steps", "5"]
        out = None
    elif case.extra == "stray-tmp":
        os.makedirs(out)
        write(os.path.join(out, "summary.json.tmp"), "{half")
    elif case.extra == "config-dev-zero":
        argv = ["run", "/dev/zero", "--out", out]
    elif case.extra == "config-dir":
        argv = ["run", case_dir, "--out", out]
    elif case.extra in ("resume-particles", "resume-out", "resume-box"):
        run_dir, _ = make_run(a.grainflow, case_dir)
        before = tree(run_dir)
        argv = ["resume", run_dir] + {"resume-particles": ["--set", "particles.count=10"],
                                      "resume-out": ["--out", os.path.join(case_dir, "elsewhere")],
                                      "resume-box": ["--set", "box.width=5"]}[case.extra]
        out = None
    elif case.extra == "no-checkpoint-yet":
        run_dir = os.path.join(case_dir, "run")
        write(cfg, BASE.replace("checkpoint_every = 10", "checkpoint_every = 0"))
        rc0, _, err0 = gftest.run(a.grainflow, ["run", cfg, "--out", run_dir, "--quiet"])
        assert rc0 == 0, err0
        argv = ["resume", run_dir]
        out = None
    elif case.extra == "settled-roundtrip":
        # The sample's bed settled, then fed back from its own final_state.csv with the defaults.
        sample = os.path.join(a.source, "samples", "brazil_nut.toml")
        settled = os.path.join(case_dir, "settled")
        rc0, _, err0 = gftest.run(a.grainflow, ["run", sample, "--out", settled, "--quiet", "--steps", "8000",
                                                "--set", "output.vtk=false", "--set", "shaking.gamma=0"])
        assert rc0 == 0, err0
        argv = ["run", sample, "--out", out, "--quiet", "--steps", "10", "--set", "output.vtk=false",
                "--set", 'particles.file="%s"' % os.path.join(settled, "final_state.csv")]
    elif case.extra == "sample-gear":
        sample = os.path.join(a.source, "samples", "brazil_nut.toml")
        argv = ["run", sample, "--out", out, "--quiet", "--steps", "300", "--integrator", "gear",
                "--set", "output.vtk=false"]
    started = time.monotonic()
    rc, _, err = gftest.run(a.grainflow, argv)
    elapsed = time.monotonic() - started
    if case.extra == "timed":
        c.check(elapsed < 1.0, "%s: refused within a second (took %.2f s)" % (case.cid, elapsed))
    tag = "%s %s" % (case.cid, " ".join(argv[:1] + argv[3:] if argv[0] == "run" else argv))
    c.equal(rc, case.code, tag + ": exit code (stderr: %r)" % err)
    lines = gftest.stderr_lines(err)
    if case.cid == "B50":
        # The fallback works: a warning naming the damaged file, then the normal run log.
        warn = [l for l in lines if "warning" in l]
        c.equal(len(warn), 1, tag + ": one warning line")
        c.check(bool(warn) and re.search(case.pattern, warn[0]) is not None, tag + ": warning %r" % warn)
        s = gftest.summary(run_dir)
        c.equal(s["steps"], 15, tag + ": resumed from the older checkpoint (step 10) for 5 steps")
        gftest.check_trace(c, os.path.join(run_dir, "trace.csv"), 0, 15)
        return
    c.equal(len(lines), case.lines, tag + ": lines on stderr %r" % lines)
    if case.pattern:
        c.check(bool(lines) and re.search(case.pattern, lines[0]) is not None,
                tag + ": message %r does not match %r" % (lines[0] if lines else "", case.pattern))
    if case.out_must_not_exist and out is not None:
        c.check(not os.path.exists(out), tag + ": output directory must not be created")
    if before is not None:
        c.check(tree(run_dir) == before, tag + ": the run directory is left as it was")
    if case.cid == "B21":
        c.equal(gftest.summary(out)["steps"], 20, tag + ": ran with allow_large_dt")
    if case.extra == "overwrite":
        s = gftest.summary(run_dir)
        c.check(s["run_id"] != old_id, tag + ": a new run id")
        c.equal(gftest.checkpoints(run_dir), ["checkpoint-000000000010.gfc", "checkpoint-000000000020.gfc"],
                tag + ": only the new run's checkpoints")
        c.check(not os.path.exists(os.path.join(run_dir, ".grainflow-old")), tag + ": no leftovers")
    if case.extra == "user-checkpoint":
        c.check(os.path.exists(os.path.join(run_dir, "checkpoint-mybackup.gfc")), tag + ": a user's checkpoint survives pruning")
        c.equal([n for n in gftest.checkpoints(run_dir) if n != "checkpoint-mybackup.gfc"],
                ["checkpoint-000000000040.gfc", "checkpoint-000000000050.gfc"], tag + ": the run keeps its newest two")
    if case.extra == "stray-tmp":
        c.check(not os.path.exists(os.path.join(out, "summary.json.tmp")), tag + ": stray .tmp removed at start")
    if case.extra in ("settled-roundtrip", "sample-gear"):
        c.equal(gftest.summary(out)["status"], "ok", tag + ": runs")


def main():
    a = gftest.parse_args(__doc__)
    c = gftest.Checker("bad_inputs")
    all_cases = cases()
    for case in all_cases:
        run_case(a, c, case)
    rows = gftest.doc_rows(a.source, "B")
    ids = {k.cid: k.code for k in all_cases}
    c.check(sorted(rows) == sorted(ids), "docs/bad_inputs.md B rows %s vs cases %s" %
            (sorted(set(rows) ^ set(ids)), "(symmetric difference)"))
    for k, code in ids.items():
        if k in rows:
            c.equal(rows[k], code, k + ": exit code in docs/bad_inputs.md")
    shutil.rmtree(a.work, ignore_errors=True)
    c.finish()


if __name__ == "__main__":
    main()
