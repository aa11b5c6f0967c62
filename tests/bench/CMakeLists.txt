# Smoke test of tools/bench.py (issue 6): every part of `bench.py all` on a tiny bed (200
# grains, 50 steps, 1 repeat, --peer none); checks that the CSV / Markdown outputs exist and
# have their columns. Measures nothing worth keeping; finishes in well under 30 s.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME bench_smoke
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_bench_smoke.py
                   $<TARGET_FILE:grainflow> ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke)
  set_tests_properties(bench_smoke PROPERTIES LABELS unit TIMEOUT 120)
endif()
