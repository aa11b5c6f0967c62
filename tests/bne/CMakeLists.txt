# Brazil-nut study (issue 5): the energy budget of the shaken bed (C++), the sweep / plot
# tooling on a cut-down 2 x 2 sweep (Python, stdlib; the plots need /usr/bin/python3 with
# matplotlib and are skipped with 77 without it), and the long physics check (Gamma 1.5 rises,
# Gamma 0.85 does not; GRAINFLOW_SHORT=1 runs its cut-down form).
find_package(Python3 REQUIRED COMPONENTS Interpreter)

add_executable(test_bne_energy test_energy_budget.cpp)
target_link_libraries(test_bne_energy PRIVATE grainflow_testkit)
add_test(NAME bne_energy_budget COMMAND test_bne_energy)
set_tests_properties(bne_energy_budget PROPERTIES LABELS "unit" TIMEOUT 300)

add_test(NAME bne_sweep_ci
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_sweep_ci.py
          $<TARGET_FILE:grainflow> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/sweep_ci)
set_tests_properties(bne_sweep_ci PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77 TIMEOUT 600)

# tools/bne_ensemble.py and tools/plot_bne.py on synthetic sweeps. They need numpy and matplotlib:
# Debian's /usr/bin/python3 (as tests/reliability and tests/python use) when it exists, else the
# Python found; 77 = skipped without numpy (or, for the plots, matplotlib).
if(EXISTS /usr/bin/python3)
  set(_bne_numpy_python /usr/bin/python3)
else()
  set(_bne_numpy_python ${Python3_EXECUTABLE})
endif()
add_test(NAME bne_ensemble
  COMMAND ${_bne_numpy_python} ${CMAKE_CURRENT_SOURCE_DIR}/test_ensemble.py ${CMAKE_CURRENT_BINARY_DIR}/ensemble)
set_tests_properties(bne_ensemble PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77 TIMEOUT 300
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")

add_test(NAME bne_physics_long
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_bne_physics.py
          $<TARGET_FILE:grainflow> ${PROJECT_SOURCE_DIR}/samples/brazil_nut.toml
          ${CMAKE_CURRENT_BINARY_DIR}/physics_long)
set_tests_properties(bne_physics_long PROPERTIES LABELS "long" TIMEOUT 1800 PROCESSORS 2)

# tools/bne_claims.py: the paper's four claims decided on hand-made aggregates (stdlib).
add_test(NAME bne_claims COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_claims.py
                                 ${CMAKE_CURRENT_BINARY_DIR}/claims)
set_tests_properties(bne_claims PROPERTIES LABELS "unit" TIMEOUT 120 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
