# Smoke test of tools/bench.py (issue 6): every part of `bench.py all` on a tiny bed (200
# grains, 50 steps, 1 repeat, --peer none); checks that the CSV / Markdown outputs exist and
# have their columns. Measures nothing worth keeping; finishes in well under 30 s.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME bench_smoke
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_bench_smoke.py
                   $<TARGET_FILE:grainflow> ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke)
  set_tests_properties(bench_smoke PROPERTIES LABELS unit TIMEOUT 120)
  # grainflow against LAMMPS on the shaken sample (issue 12): with LAMMPS's conventions the two
  # codes' traces agree to 2e-4 in kinetic energy for 600 steps; skipped without `lmp`.
  add_test(NAME shaken_twin
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_shaken_twin.py
                   $<TARGET_FILE:grainflow> ${CMAKE_CURRENT_BINARY_DIR}/shaken_twin 600)
  set_tests_properties(shaken_twin PROPERTIES LABELS unit SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()
