find_package(Python3 REQUIRED COMPONENTS Interpreter)
# The layer rule (tools/check_layers.py): on the source tree it must pass; on the canary tree
# (a core header including an engine header) it must fail, so the check can catch a violation.
add_test(NAME layers COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/check_layers.py ${PROJECT_SOURCE_DIR})
add_test(NAME layers_canary COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/check_layers.py
                                    ${CMAKE_CURRENT_SOURCE_DIR}/canary)
set_tests_properties(layers PROPERTIES LABELS "unit")
set_tests_properties(layers_canary PROPERTIES LABELS "unit" WILL_FAIL TRUE)

# Installability: install into a fresh prefix, build samples/cpp against it with
# find_package(grainflow), run the driver (it checks its own results and exits non-zero on a
# wrong one).
# (Not in the sanitizer builds: their instrumented libraries need the sanitizer runtime in the
# consumer too.)
if(NOT GRAINFLOW_WITH_ASAN AND NOT GRAINFLOW_WITH_TSAN)
add_test(NAME install_and_driver
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_and_driver.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR}
          ${PROJECT_SOURCE_DIR}/samples/cpp ${CMAKE_CURRENT_BINARY_DIR}/install_test)
set_tests_properties(install_and_driver PROPERTIES LABELS "unit" TIMEOUT 600 RUN_SERIAL TRUE)
endif()

# The tree is formatted by .clang-format (skipped when clang-format is missing).
add_test(NAME format COMMAND sh ${PROJECT_SOURCE_DIR}/tools/check_format.sh)
set_tests_properties(format PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77)
