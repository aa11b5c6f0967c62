# Reliability (issue 7): exact checkpoints and resume, kill safety, the bad-input catalogue
# (docs/bad_inputs.md), run-time guards, a full disk. The scripts are stdlib-only Python run by
# /usr/bin/python3 against the real grainflow binary.
add_executable(test_reliability test_checkpoint.cpp test_inputs.cpp)
target_link_libraries(test_reliability PRIVATE grainflow_testkit)
add_test(NAME reliability_checkpoint COMMAND test_reliability)
# `tsan`: under ThreadSanitizer CI sets GRAINFLOW_TEST_BACKENDS=serial,tbb (see tests/testkit.hpp).
set_tests_properties(reliability_checkpoint PROPERTIES LABELS "unit;tsan" ENVIRONMENT "OMP_WAIT_POLICY=passive")

set(_py /usr/bin/python3)
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_CURRENT_BINARY_DIR}/work)
foreach(_t restart_equality kill_safety bad_inputs runtime_guards disk_full run_dir_safety fused_equality)
  add_test(NAME reliability_${_t}
    COMMAND ${_py} ${_dir}/${_t}.py --grainflow $<TARGET_FILE:grainflow> --source ${PROJECT_SOURCE_DIR}
            --work ${_work}/${_t})
  # OpenMP threads spin while waiting by default, which starves a shared 2-core machine.
  set_tests_properties(reliability_${_t} PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77
    ENVIRONMENT "OMP_WAIT_POLICY=passive" TIMEOUT 300)
endforeach()
if(GRAINFLOW_WITH_ASAN OR GRAINFLOW_WITH_TSAN)
  # A sanitizer's shadow memory cannot live under ulimit -v (run_dir_safety skips R6 then).
  set_property(TEST reliability_run_dir_safety APPEND PROPERTY ENVIRONMENT "GRAINFLOW_SANITIZED=1")
endif()
set_tests_properties(reliability_disk_full PROPERTIES RUN_SERIAL TRUE
  ENVIRONMENT "OMP_WAIT_POLICY=passive;LSAN_OPTIONS=suppressions=${_dir}/lsan.supp:print_suppressions=0")

# The guards under Gear (the wall kernel records the escaped particle at its predicted
# position, so the message names it even after the corrector moved it).
add_test(NAME reliability_runtime_guards_gear
  COMMAND ${_py} ${_dir}/runtime_guards.py --grainflow $<TARGET_FILE:grainflow> --source ${PROJECT_SOURCE_DIR}
          --work ${_work}/runtime_guards_gear --integrator gear)
set_tests_properties(reliability_runtime_guards_gear PROPERTIES LABELS "unit" TIMEOUT 300)
