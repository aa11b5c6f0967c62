# Physics against formulas, each on every backend.
add_executable(test_physics test_collision.cpp test_incline.cpp test_conservation.cpp)
target_link_libraries(test_physics PRIVATE grainflow_testkit)
add_test(NAME physics COMMAND test_physics)
set_tests_properties(physics PROPERTIES LABELS "unit")
