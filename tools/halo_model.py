#!/usr/bin/env python3
"""Halo volume of an MPI domain decomposition of real grainflow beds, and a scaling model built on
it (issue 19, docs/scale-out.md).

    /usr/bin/python3 tools/halo_model.py [--bed NAME=CSV ...] [--ranks 2,3,4,8,...] \\
        [--skin 0.3] [--out docs/bench] [--per-step-seconds 3D=2.8e-7,2D=1.5e-7]

For each bed (a grainflow CSV: x,y[,z],radius,...; final_state.csv or a bench bed) and each rank
count R it cuts the occupied region by recursive coordinate bisection balanced by grain count (at
each level the longer extent of the grains' bounding box, cut at the count quantile R1/R with
R1 = R // 2, so R need not be a power of two), and measures per rank:

- owned grains (min, mean, max; imbalance = max / mean),
- ghosts: the grains of other ranks that an owned grain can touch before the next neighbour
  rebuild. A small grain i is a ghost of rank r when its distance to r's region is below
  r_i + r_small + skin, with r_small the largest small-grain radius. Grains larger than twice the
  median radius (the intruder) are "large": replicated on every rank instead (their few pair
  forces summed by the owner of the large grain from each rank's partial rows, see
  docs/scale-out.md), so they do not widen every halo. The "naive" column uses one halo width
  for all, r_i + r_max + skin with r_max the intruder's radius, as a code without that treatment
  would (LAMMPS's neighbor multi + comm_modify mode multi is the same idea per type),
- neighbour ranks (ranks owning at least one ghost) and the bytes a rank receives per step for its
  ghosts' positions, velocities and spins (2D 5 doubles, 3D 9 doubles, plus a 4-byte id).

Then a model of one step on R ranks for 3D beds of 10^7 and 10^8 spheres (strong scaling) and of
10^5 spheres per rank (weak scaling): compute = (N/R) c, with c the measured seconds per
particle-step of one core (docs/bench/peer_3d.md, 10^5 spheres, 1 thread); ghosts = the measured
cube law (the shell of the halo width around a cubic domain at the 3D bed's number density,
checked against the measured slab) times the bytes per ghost, and half a ghost's pairs computed
again; communication = 6 staged messages (faces, as LAMMPS forwards edges and
corners through them) of latency alpha, the bytes at bandwidth beta, and an allreduce of the
rebuild check (2 log2 R latencies); efficiency = compute / (compute + communication). The
interconnect is stated, not measured (no cluster here): alpha = 2 us, beta = 1 GB/s per rank (a
200 Gb/s link shared by 24 ranks per node, about what an HDR InfiniBand node gives each core).

Writes OUT/halo.csv and OUT/halo.md. numpy only; deterministic.
"""

import argparse
import csv
import math
import os
import sys

import numpy as np

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CACHE = os.path.expanduser("~/.cache/grainflow-bench")
DEFAULT_BEDS = [
    ("2D settled bed, 10^5 disks", os.path.join(CACHE, "bed-v2-n100000", "bed.csv")),
    ("3D settled bed, 10^5 spheres", os.path.join(CACHE, "3d", "bed-v1-n100000", "bed.csv")),
]
ALPHA = 2e-6  # s per message (stated)
BETA = 1e9  # bytes/s per rank (stated)


def die(msg):
    print("halo_model: " + msg, file=sys.stderr)
    sys.exit(2)


def read_bed(path):
    if not os.path.exists(path):
        die("no bed file %s (make it with tools/bench.py / tools/bench_3d.py, or pass --bed NAME=CSV)" % path)
    with open(path) as f:
        rows = list(csv.DictReader(l for l in f if not l.startswith("#")))
    if not rows or "radius" not in rows[0]:
        die("%s: not a grainflow CSV with x,y[,z],radius columns" % path)
    dim = 3 if "z" in rows[0] else 2
    keys = ["x", "y", "z"][:dim]
    x = np.array([[float(r[k]) for k in keys] for r in rows])
    rad = np.array([float(r["radius"]) for r in rows])
    return x, rad


def rcb(x, ranks):
    """Owner of each grain and each rank's region (lo, hi; -inf/inf at the outside)."""
    n, dim = x.shape
    owner = np.empty(n, dtype=np.int64)
    regions = [None] * ranks

    def split(idx, lo, hi, first, count):
        if count == 1:
            owner[idx] = first
            regions[first] = (lo.copy(), hi.copy())
            return
        ext = x[idx].max(axis=0) - x[idx].min(axis=0)
        axis = int(np.argmax(ext))
        order = idx[np.argsort(x[idx, axis], kind="stable")]
        left = count // 2
        k = int(round(len(order) * left / count))
        cut = 0.5 * (x[order[k - 1], axis] + x[order[k], axis])
        hi_l, lo_r = hi.copy(), lo.copy()
        hi_l[axis] = cut
        lo_r[axis] = cut
        split(order[:k], lo, hi_l, first, left)
        split(order[k:], lo_r, hi, first + left, count - left)

    split(np.arange(n), np.full(dim, -np.inf), np.full(dim, np.inf), 0, ranks)
    return owner, regions


def halo(x, rad, ranks, skin):
    dim = x.shape[1]
    owner, regions = rcb(x, ranks)
    med = float(np.median(rad))
    large = rad > 2.0 * med
    r_small = float(rad[~large].max())
    r_max = float(rad.max())
    bytes_per_ghost = 8 * (5 if dim == 2 else 9) + 4
    owned, ghosts, naive, nbrs = [], [], [], []
    for r in range(ranks):
        lo, hi = regions[r]
        d = np.sqrt((np.maximum(lo - x, 0.0) ** 2 + np.maximum(x - hi, 0.0) ** 2).sum(axis=1))
        other = owner != r
        g = other & ~large & (d < rad + r_small + skin)
        gn = other & (d < rad + r_max + skin)
        owned.append(int((owner == r).sum()))
        ghosts.append(int(g.sum()))
        naive.append(int(gn.sum()))
        nbrs.append(len(set(owner[g].tolist())))
    owned, ghosts, naive, nbrs = map(np.array, (owned, ghosts, naive, nbrs))
    return {
        "ranks": ranks, "grains": len(x), "large": int(large.sum()), "owned_min": int(owned.min()),
        "owned_mean": float(owned.mean()), "owned_max": int(owned.max()),
        "imbalance": float(owned.max() / owned.mean()), "ghosts_mean": float(ghosts.mean()),
        "ghosts_max": int(ghosts.max()), "halo_fraction": float(ghosts.sum() / owned.sum()),
        "naive_fraction": float(naive.sum() / owned.sum()), "neighbours_mean": float(nbrs.mean()),
        "neighbours_max": int(nbrs.max()), "bytes_max": int(ghosts.max() * bytes_per_ghost),
        "bytes_per_ghost": bytes_per_ghost, "r_small": r_small, "r_max": r_max,
    }


def cube_law(rho, h):
    """Ghosts of a cubic domain of n grains at number density rho: the shell of width h around it."""
    def g(n):
        side = (n / rho) ** (1.0 / 3.0)
        return rho * ((side + 2 * h) ** 3 - side ** 3)
    return g


def model(ghosts_of, c, bytes_per_ghost):
    """One step on R ranks: compute (owned grains plus half of each ghost's pairs, evaluated again
    by the ghost's rank for the bitwise-equal scheme) and communication; efficiency against one
    rank holding everything."""
    def step(n_per_rank, ranks):
        if ranks == 1:
            return n_per_rank * c, 0.0, 0.0
        g = ghosts_of(n_per_rank)
        comp = (n_per_rank + 0.5 * g) * c
        comm = 6 * ALPHA + g * bytes_per_ghost / BETA + 2 * math.log2(ranks) * ALPHA
        return comp, comm, g

    out = []
    for n_total in (1e7, 1e8):
        for ranks in (1, 8, 64, 1024):
            comp, comm, g = step(n_total / ranks, ranks)
            out.append(("strong", n_total, ranks, n_total / ranks, g, comp, comm, n_total * c / ranks / (comp + comm)))
    for ranks in (1, 64, 1024):
        n = 1e5
        comp, comm, g = step(n, ranks)
        out.append(("weak", n * ranks, ranks, n, g, comp, comm, n * c / (comp + comm)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", action="append", default=[], help="NAME=CSV (default: the cached 2D and 3D 10^5 beds)")
    ap.add_argument("--ranks", default="2,3,4,8,16,32,64,128,256,1024")
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--seconds-per-particle-step", type=float, default=1.0 / 3.56e6,
                    help="one core, 3D (docs/bench/peer_3d.md: 3.56e6 particle-steps/s at 10^5 spheres, 1 thread)")
    ap.add_argument("--out", default=os.path.join(SRC, "docs", "bench"))
    a = ap.parse_args(argv)
    beds = [tuple(b.split("=", 1)) for b in a.bed] if a.bed else DEFAULT_BEDS
    for b in beds:
        if len(b) != 2:
            die("--bed wants NAME=CSV, got %r" % "=".join(b))
    try:
        ranks = [int(r) for r in a.ranks.split(",")]
    except ValueError:
        die("--ranks wants a comma list of integers, got %r" % a.ranks)
    if any(r < 2 for r in ranks):
        die("--ranks: every rank count must be at least 2, got %r" % a.ranks)
    results = {}
    for name, path in beds:
        x, rad = read_bed(path)
        rows = []
        for r in ranks:
            if r > len(x) // 4:
                continue
            rows.append(halo(x, rad, r, a.skin))
            print("%s R=%d: halo %.3f (naive %.3f), imbalance %.3f" % (
                name, r, rows[-1]["halo_fraction"], rows[-1]["naive_fraction"], rows[-1]["imbalance"]), flush=True)
        # Number density of the bed: grains over the volume under the top grain (a lower bound).
        top = (x + rad[:, None]).max(axis=0)
        bottom = (x - rad[:, None]).min(axis=0)
        rho = len(x) / float(np.prod(top - bottom))
        results[name] = (path, x.shape[1], rows, rho, float(rad.mean()))

    os.makedirs(a.out, exist_ok=True)
    cols = ["bed", "ranks", "grains", "large", "owned_min", "owned_mean", "owned_max", "imbalance", "ghosts_mean",
            "ghosts_max", "halo_fraction", "naive_fraction", "neighbours_mean", "neighbours_max", "bytes_max"]
    with open(os.path.join(a.out, "halo.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for name, (_, _, rows, _, _) in results.items():
            for r in rows:
                w.writerow([name] + [("%.4g" % r[k]) if isinstance(r[k], float) else r[k] for k in cols[1:]])

    md = ["# Halo volume of a recursive-bisection decomposition, and the scale-out model", "",
          "Generated by `/usr/bin/python3 tools/halo_model.py` (see its docstring for the definitions; "
          "docs/scale-out.md reads it). Skin %.3g." % a.skin, ""]
    law3 = None
    for name, (path, dim, rows, rho, r_mean) in results.items():
        md += ["## %s" % name, "", "`%s`, %d grains, %d large (replicated); small-grain halo width r_i + %.3f + skin, "
               "naive r_i + %.3f + skin." % (path.replace(os.path.expanduser("~"), "~"), rows[0]["grains"],
                                             rows[0]["large"], rows[0]["r_small"], rows[0]["r_max"]), "",
               "| ranks | owned min / mean / max | imbalance | ghosts mean / max | halo fraction | naive halo fraction "
               "| neighbour ranks mean / max | ghost bytes per step, largest rank |",
               "|---:|---|---:|---|---:|---:|---|---:|"]
        for r in rows:
            md.append("| %d | %d / %.0f / %d | %.3f | %.0f / %d | %.3f | %.3f | %.1f / %d | %s |" % (
                r["ranks"], r["owned_min"], r["owned_mean"], r["owned_max"], r["imbalance"], r["ghosts_mean"],
                r["ghosts_max"], r["halo_fraction"], r["naive_fraction"], r["neighbours_mean"], r["neighbours_max"],
                "{:,}".format(r["bytes_max"])))
        md.append("")
        if dim == 3:
            law3 = (rho, rows[0]["r_small"] + r_mean + a.skin, rows[0]["bytes_per_ghost"], rows)
    if law3:
        rho, h, bpg, rows3 = law3
        g = cube_law(rho, h)
        check = ", ".join("R = %d: measured %.0f, cube law %.0f" % (r["ranks"], r["ghosts_mean"], g(r["owned_mean"]))
                          for r in rows3 if r["ranks"] in (8, 64, 1024))
        md += ["## Model (3D)", "",
               "Ghosts per rank from the cube law: a cubic domain of n spheres at the 3D bed's number density "
               "%.4f per unit volume has n ghosts = rho ((L + 2h)^3 - L^3), L = (n / rho)^(1/3), h = %.3f (the "
               "largest small radius + the mean radius + skin). The measured slab bed has fewer, its domains being "
               "columns cut only across (%s): the cube law is the conservative one for a large 3D box. "
               "Compute %.3g s per particle-step (one core) for the owned spheres plus half a ghost's worth each "
               "(a pair across a boundary is evaluated on both sides, for the bitwise-equal scheme). "
               "Communication per step: 6 messages x %.0f us latency, the ghosts' %d bytes each at %.1f GB/s, and an "
               "allreduce of the rebuild check (2 log2 R latencies). Stated interconnect, not measured. Efficiency "
               "= ideal time (N / R) c over the modelled step." % (
                   rho, h, check, a.seconds_per_particle_step, ALPHA * 1e6, bpg, BETA / 1e9), "",
               "| scaling | spheres | ranks | per rank | ghosts per rank | compute ms/step | communication ms/step "
               "| parallel efficiency |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for kind, nt, rk, n, gh, comp, comm, eff in model(g, a.seconds_per_particle_step, bpg):
            md.append("| %s | %.3g | %d | %.3g | %.3g | %.3g | %.3g | %.3f |" % (
                kind, nt, rk, n, gh, comp * 1e3, comm * 1e3, eff))
        md.append("")
    with open(os.path.join(a.out, "halo.md"), "w") as f:
        f.write("\n".join(md))
    print("halo_model: wrote %s/halo.csv and halo.md" % a.out)


if __name__ == "__main__":
    main()
