"""Helpers shared by the Python tests of tests/bne (standard library only)."""

import csv
import math
import os
import subprocess
import sys

SKIP = 77  # ctest SKIP_RETURN_CODE


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)
    print(f"ok: {msg}", flush=True)


def has_matplotlib(python="/usr/bin/python3"):
    if not os.access(python, os.X_OK):
        return False
    r = subprocess.run([python, "-c", "import matplotlib, numpy"], capture_output=True)
    return r.returncode == 0


def compact_heights(trace_path, start_time, period):
    """Intruder height of the most compact bed (most grain contacts) of each whole cycle since
    the shaking start, with the height at the start first: [(cycles, height), ...]."""
    rows = []
    with open(trace_path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):  # skip the run id line
            try:
                rows.append(((float(r["time"]) - start_time) / period, float(r["intruder_height"]),
                             int(r["contacts"])))
            except (KeyError, ValueError):
                continue
    rows = [r for r in rows if r[0] >= -1e-9]
    if not rows:
        return []
    out = [(rows[0][0], rows[0][1])]
    groups = {}
    for c, h, n in rows[1:]:
        groups.setdefault(math.ceil(c - 1e-6) - 1, []).append((c, h, n))  # cycle k is (k, k + 1]
    typical = sorted(len(g) for g in groups.values())[len(groups) // 2] if groups else 0
    last = max(groups) if groups else -1
    for k in sorted(groups):
        g = groups[k]
        if k == last and len(g) < typical / 2:
            continue  # a barely started last cycle
        c, h, _ = max(g, key=lambda r: (r[2], -r[1]))
        out.append((c, h))
    return out
