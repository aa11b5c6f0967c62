# The Python module's tests (pytest under Debian's /usr/bin/python3, which has NumPy and pytest).
if(GRAINFLOW_PYTHON_BUILT)
  add_test(NAME python_module COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_module.py)
  set_tests_properties(python_module PROPERTIES LABELS "unit" TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;GRAINFLOW_SOURCE_DIR=${PROJECT_SOURCE_DIR};GRAINFLOW_BINARY=$<TARGET_FILE:grainflow>;OMP_WAIT_POLICY=passive")
endif()
