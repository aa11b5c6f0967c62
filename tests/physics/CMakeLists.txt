# Physics units, no time integration of a system: the laws and integrators against formulas,
# the detectors against a brute-force search.
add_executable(test_physics laws/test_linear_spring.cpp laws/test_hertz_mindlin.cpp laws/test_lanes.cpp integrators/test_integrators.cpp test_detectors.cpp)
target_link_libraries(test_physics PRIVATE grainflow_testkit)
add_test(NAME physics COMMAND test_physics)
set_tests_properties(physics PROPERTIES LABELS "unit;tsan")
