# Backend equivalence and determinism under threads.
add_executable(test_parallel test_backends.cpp)
target_link_libraries(test_parallel PRIVATE grainflow_testkit)
target_compile_definitions(test_parallel PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME parallel COMMAND test_parallel)
# Passive OpenMP waiting: the 4-thread cases over-subscribe 2 cores, where spinning threads
# would only slow each other down.
set_tests_properties(parallel PROPERTIES LABELS "unit" ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
add_test(NAME parallel_tsan COMMAND test_parallel "[stress]")
set_tests_properties(parallel_tsan PROPERTIES LABELS "tsan")
