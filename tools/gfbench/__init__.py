"""grainflow benchmarks (issue 6), run as tools/bench.py: the paper's profile tables and scaling
figures, a peer comparison with LAMMPS, memory and the Brazil-nut overhead. Standard library
only; grainflow's own defaults come from `grainflow config --defaults` (engine.py)."""
