# System physics against formulas, each on every backend: collisions, incline, conservation.
add_executable(test_system test_spheres.cpp test_collision.cpp test_incline.cpp test_conservation.cpp test_reference_hash.cpp test_hertz.cpp test_rolling.cpp test_walls.cpp)
target_link_libraries(test_system PRIVATE grainflow_testkit)
target_compile_definitions(test_system PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME system COMMAND test_system)
set_tests_properties(system PROPERTIES LABELS "unit")
