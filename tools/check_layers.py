#!/usr/bin/env python3
"""The layer check: no file of a lower layer includes a header of a higher one.

Layers, lowest first (each may include its own and lower layers only):
  core     engine/core/
  physics  algorithms/
  engine   engine/sim/
  vtk      engine/io/vtk/        (the VTK writers and their Frame; below io, which feeds them)
  io       engine/io/
  app      engine/app/, tools/*.cpp
A project include is any #include "X" whose X starts with engine/ or algorithms/. Also checks
that every project include names an existing file. usage: check_layers.py SOURCE_DIR
Exit 0 when clean, 1 with one line per violation.
"""
import os
import re
import sys

LAYERS = [("core", "engine/core/"), ("physics", "algorithms/"), ("engine", "engine/sim/"), ("vtk", "engine/io/vtk/"),
          ("io", "engine/io/"),
          ("app", "engine/app/"), ("app", "tools/")]
RANK = {"core": 0, "physics": 1, "engine": 2, "vtk": 2.5, "io": 3, "app": 4}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def layer_of(path):
    for name, prefix in LAYERS:
        if path.startswith(prefix):
            return name
    return None


def main(root):
    bad = []
    checked = 0
    for top in ("engine", "algorithms", "tools"):
        for dirpath, _, files in os.walk(os.path.join(root, top)):
            for f in files:
                if not f.endswith((".hpp", ".cpp", ".h")):
                    continue
                rel = os.path.relpath(os.path.join(dirpath, f), root).replace(os.sep, "/")
                own = layer_of(rel)
                if own is None:
                    continue
                checked += 1
                with open(os.path.join(root, rel), encoding="utf-8") as fh:
                    for n, line in enumerate(fh, 1):
                        m = INCLUDE.match(line)
                        if not m:
                            continue
                        inc = m.group(1)
                        if not inc.startswith(("engine/", "algorithms/")):
                            continue
                        if not os.path.exists(os.path.join(root, inc)):
                            bad.append("%s:%d: includes %s, which does not exist" % (rel, n, inc))
                            continue
                        target = layer_of(inc)
                        if target is None or RANK[target] > RANK[own]:
                            bad.append("%s:%d: layer %s includes %s of layer %s" % (rel, n, own, inc, target))
    for b in bad:
        print(b)
    print("check_layers: %d files, %d violations" % (checked, len(bad)))
    return 1 if bad or checked == 0 else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "."))
