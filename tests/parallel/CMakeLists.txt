# Backend equivalence and determinism under threads.
add_executable(test_parallel test_backends.cpp)
target_link_libraries(test_parallel PRIVATE grainflow_testkit)
target_compile_definitions(test_parallel PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME parallel COMMAND test_parallel)
# Passive OpenMP waiting: the 4-thread cases over-subscribe 2 cores, where spinning threads
# would only slow each other down.
set_tests_properties(parallel PROPERTIES LABELS "unit" ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
# A smaller OpenMP team than asked (OMP_THREAD_LIMIT=1 under --threads 2..4): the team's hand-off
# must count the threads it got (it waited for two and hung before 37c21f3's fix), with the same bits.
add_test(NAME parallel_omp_small_team COMMAND test_parallel "[tiles]")
set_tests_properties(parallel_omp_small_team PROPERTIES LABELS "unit" ENVIRONMENT "OMP_THREAD_LIMIT=1" TIMEOUT 300)
add_test(NAME parallel_tsan COMMAND test_parallel "[stress]")
set_tests_properties(parallel_tsan PROPERTIES LABELS "tsan")
if(GRAINFLOW_WITH_TSAN)
  # The canary must be reported (a plain int raced by two threads) and its control must not.
  add_executable(tsan_canary tsan_canary.cpp)
  target_link_libraries(tsan_canary PRIVATE grainflow::app grainflow_flags)
  add_test(NAME tsan_canary_race COMMAND tsan_canary race)
  set_tests_properties(tsan_canary_race PROPERTIES LABELS "tsan" PASS_REGULAR_EXPRESSION "ThreadSanitizer: data race")
  add_test(NAME tsan_canary_atomic COMMAND tsan_canary atomic)
  set_tests_properties(tsan_canary_atomic PROPERTIES LABELS "tsan" FAIL_REGULAR_EXPRESSION "ThreadSanitizer"
                       PASS_REGULAR_EXPRESSION "tsan_canary atomic: 2 threads ran blocks")
endif()
