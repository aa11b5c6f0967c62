#!/usr/bin/env python3
"""grainflow benchmarks (issue 6): profile, scaling, peer, memory, brazil, all, bed; see
`tools/bench.py --help`. The code is the package tools/gfbench/ (cli.py has the options)."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from gfbench.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
