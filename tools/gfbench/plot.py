"""Drawing the scaling figures: runs tools/bench_plot.py (matplotlib) with Debian's
/usr/bin/python3 on the output directory, unless --no-plots."""

import os
import subprocess

from .common import HERE, log


def plot(ctx):
    if ctx.args.no_plots:
        return
    py = "/usr/bin/python3"
    if not os.path.exists(py):
        log("bench: no /usr/bin/python3: plots skipped")
        return
    r = subprocess.run([py, os.path.join(HERE, "bench_plot.py"), ctx.out], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        lines = r.stdout.strip().splitlines()
        log("bench: plots not drawn: " + (lines[-1] if lines else "tools/bench_plot.py failed"))
    elif r.stdout.strip():
        log(r.stdout.strip())

