# The Python module `grainflow` (pybind11, Debian pybind11-dev), built into build/python:
#   PYTHONPATH=build/python /usr/bin/python3 -c "import grainflow"
# and installed into the prefix's Python site directory by cmake --install.
pybind11_add_module(grainflow_python MODULE grainflow_module.cpp)
set_target_properties(grainflow_python PROPERTIES OUTPUT_NAME grainflow LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(grainflow_python PRIVATE grainflow::app grainflow_flags)
if(NOT GRAINFLOW_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib', vars={'base': '', 'platbase': ''}).lstrip('/'))"
                  OUTPUT_VARIABLE GRAINFLOW_PYTHON_INSTALL_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
install(TARGETS grainflow_python LIBRARY DESTINATION ${GRAINFLOW_PYTHON_INSTALL_DIR})
