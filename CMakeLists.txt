# grainflow: parallel DEM of granular materials (2D disks), oneTBB / OpenMP backends.
cmake_minimum_required(VERSION 3.22)
project(grainflow VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRAINFLOW_WITH_TESTS "Build the Catch2 test suite" ON)
option(GRAINFLOW_WITH_ASAN "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(GRAINFLOW_WITH_TSAN "Build with ThreadSanitizer" OFF)
option(GRAINFLOW_WITH_NATIVE "Tune for this CPU (-march=native)" OFF)
option(GRAINFLOW_WITH_FUZZ "Build the libFuzzer harness (needs clang)" OFF)
option(GRAINFLOW_WITH_PYTHON "Build the Python module (when pybind11 is found)" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(OpenMP REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # summary.json (io)
find_package(CLI11 2 REQUIRED)          # the command line (app)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(GRAINFLOW_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/grainflow)
set(GRAINFLOW_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/grainflow)

# Build flags of grainflow's own code (PRIVATE to every target; the sanitizer and fuzz presets
# add to them). -fno-math-errno: sqrt becomes one instruction (no errno branch); grainflow
# never reads errno. -Wno-psabi: the packed kernels' helpers take and return 32-byte vectors
# (engine/core/lanes.hpp) and are always inlined into AVX2 code; GCC still notes, at link time
# under LTO where a source's pragmas no longer apply, that such a call would change the ABI.
add_library(grainflow_flags INTERFACE)
target_compile_options(grainflow_flags INTERFACE -fno-math-errno -Wall -Wextra -Wno-psabi)
target_link_options(grainflow_flags INTERFACE -Wno-psabi)
if(GRAINFLOW_WITH_NATIVE)
  target_compile_options(grainflow_flags INTERFACE -march=native)
endif()
if(GRAINFLOW_WITH_ASAN)
  # -fno-sanitize=vptr: oneTBB 2021.8's flow graph downcasts its task objects in a way the vptr
  # check flags ("downcast ... does not point to an object of type 'apply_body_task_bypass'",
  # _flow_graph_impl.h:368) in code we do not own; every other UB check stays on.
  target_compile_options(grainflow_flags INTERFACE -fsanitize=address,undefined -fno-sanitize=vptr -fno-omit-frame-pointer
                                                   -fno-sanitize-recover=undefined)
  target_link_options(grainflow_flags INTERFACE -fsanitize=address,undefined)
endif()
if(GRAINFLOW_WITH_TSAN)
  target_compile_options(grainflow_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(grainflow_flags INTERFACE -fsanitize=thread)
endif()

# The layers, each a library that links only the layer below it (docs/DESIGN-NOTES.md; the
# layer test, tools/check_layers.py, checks that no header includes a higher layer):
#   core     engine/core      vocabulary: vectors, particles, pair list, executor, hash, files
#   physics  algorithms       contact laws, integrators, detectors, their registries   -> core
#   engine   engine/sim       Simulation, stage table, kernels, observers               -> physics
#   io       engine/io        config, set-up, outputs, checkpoints, VTK                 -> engine
#   app      engine/app       the run loop                                              -> io
# and the executable (tools/grainflow_main.cpp, the CLI) on app.
function(grainflow_layer target alias)
  add_library(${target} STATIC ${ARGN})
  add_library(grainflow::${alias} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${alias} POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                              $<INSTALL_INTERFACE:${GRAINFLOW_INSTALL_INCLUDEDIR}>)
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:grainflow_flags>)
endfunction()

grainflow_layer(grainflow_core core
  engine/core/atomic_file.cpp
  engine/core/executor.cpp
  engine/core/pair_list.cpp
  engine/core/suggest.cpp
  engine/core/version.cpp
)
target_compile_definitions(grainflow_core PUBLIC EIGEN_MPL2_ONLY PRIVATE GRAINFLOW_VERSION_STRING="${PROJECT_VERSION}")
# The commit the binary was built from (summary.json "grainflow_commit", --version): refreshed
# at every build, the header rewritten only when it changes.
set(GRAINFLOW_COMMIT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/grainflow_git_commit.hpp)
add_custom_target(grainflow_git_commit
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${GRAINFLOW_COMMIT_HEADER}
          -P ${PROJECT_SOURCE_DIR}/tools/cmake/git_commit.cmake
  BYPRODUCTS ${GRAINFLOW_COMMIT_HEADER}
  COMMENT "grainflow: recording the git commit")
add_dependencies(grainflow_core grainflow_git_commit)
target_include_directories(grainflow_core PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
# -ffp-contract=off is a usage requirement, not a private flag: the laws and integrators are
# inline templates compiled in the consumer's translation units, and bit-identical results need
# every build to round alike (no FMA contraction).
target_compile_options(grainflow_core PUBLIC -ffp-contract=off)
target_link_libraries(grainflow_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE TBB::tbb OpenMP::OpenMP_CXX)

grainflow_layer(grainflow_physics physics
  algorithms/detection/all_pairs.cpp
  algorithms/detection/cells.cpp
)
target_link_libraries(grainflow_physics PUBLIC grainflow_core PRIVATE TBB::tbb)

grainflow_layer(grainflow_engine engine
  engine/sim/contact_model.cpp
  engine/sim/kernels.cpp
  engine/sim/neighbours.cpp
  engine/sim/observers.cpp
  engine/sim/strobe.cpp
  engine/sim/simulation.cpp
  engine/sim/domains.cpp
  engine/sim/step_runner.cpp
  engine/sim/walls.cpp
)
target_link_libraries(grainflow_engine PUBLIC grainflow_physics PRIVATE TBB::tbb)

add_subdirectory(engine/io/vtk)

grainflow_layer(grainflow_io io
  engine/io/checkpoint.cpp
  engine/io/config.cpp
  engine/io/frame_output.cpp
  engine/io/setup.cpp
  engine/io/deposit.cpp
  engine/io/text_output.cpp
)
target_link_libraries(grainflow_io PUBLIC grainflow_engine PRIVATE grainflow_vtk nlohmann_json::nlohmann_json)

grainflow_layer(grainflow_app app engine/app/cli.cpp engine/app/run.cpp engine/app/run_dir.cpp)
target_link_libraries(grainflow_app PUBLIC grainflow_io PRIVATE CLI11::CLI11)

# The umbrella target of an installed grainflow: grainflow::grainflow.
add_library(grainflow_all INTERFACE)
add_library(grainflow::grainflow ALIAS grainflow_all)
set_target_properties(grainflow_all PROPERTIES EXPORT_NAME grainflow)
target_link_libraries(grainflow_all INTERFACE grainflow_app)

add_executable(grainflow tools/grainflow_main.cpp)
target_link_libraries(grainflow PRIVATE grainflow::app grainflow_flags)

# The core-to-core round trip that the 2-thread benchmarks quote (tools/core_latency.cpp).
find_package(Threads REQUIRED)
add_executable(grainflow_core_latency tools/core_latency.cpp)
target_link_libraries(grainflow_core_latency PRIVATE Threads::Threads grainflow_flags)

# The MPI backend (issue 19): `mpirun -np R grainflow run CONFIG`, one domain per rank. AUTO
# builds it when Open MPI is found (Debian libopenmpi-dev); without it everything else is as
# before. Only the grainflow binary links MPI (not the installed libraries).
set(GRAINFLOW_WITH_MPI AUTO CACHE STRING "the MPI backend: AUTO (when MPI is found), ON or OFF")
set(GRAINFLOW_HAVE_MPI OFF)
if(NOT GRAINFLOW_WITH_MPI STREQUAL "OFF")
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    set(GRAINFLOW_HAVE_MPI ON)
    grainflow_layer(grainflow_mpi mpi engine/app/mpi_run.cpp)
    target_link_libraries(grainflow_mpi PUBLIC grainflow_app MPI::MPI_CXX PRIVATE nlohmann_json::nlohmann_json)
    target_link_libraries(grainflow PRIVATE grainflow_mpi)
    target_compile_definitions(grainflow PRIVATE GRAINFLOW_HAVE_MPI)
  elseif(GRAINFLOW_WITH_MPI STREQUAL "ON")
    message(FATAL_ERROR "GRAINFLOW_WITH_MPI=ON but no MPI was found (apt-get install libopenmpi-dev openmpi-bin)")
  endif()
endif()
message(STATUS "grainflow: MPI backend ${GRAINFLOW_HAVE_MPI}")

install(TARGETS grainflow_core grainflow_physics grainflow_engine grainflow_vtk grainflow_io grainflow_app grainflow_all
        EXPORT grainflowTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${GRAINFLOW_INSTALL_INCLUDEDIR})
install(TARGETS grainflow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY engine algorithms DESTINATION ${GRAINFLOW_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(EXPORT grainflowTargets NAMESPACE grainflow:: DESTINATION ${GRAINFLOW_INSTALL_CMAKEDIR})
configure_package_config_file(tools/cmake/grainflowConfig.cmake.in ${PROJECT_BINARY_DIR}/grainflowConfig.cmake
                              INSTALL_DESTINATION ${GRAINFLOW_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/grainflowConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/grainflowConfig.cmake ${PROJECT_BINARY_DIR}/grainflowConfigVersion.cmake
        DESTINATION ${GRAINFLOW_INSTALL_CMAKEDIR})

# The Python module, on by default when pybind11 and Python's headers are found.
set(GRAINFLOW_PYTHON_BUILT OFF)
# (Not in the sanitizer and fuzz builds: an instrumented extension cannot load into Python.)
if(GRAINFLOW_WITH_PYTHON AND NOT GRAINFLOW_WITH_FUZZ AND NOT GRAINFLOW_WITH_ASAN AND NOT GRAINFLOW_WITH_TSAN)
  # The module is built for the Python 3 found first (ABI 3.11 here, which Debian's
  # /usr/bin/python3 with NumPy and pytest imports; the tests run under it).
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG QUIET)
  if(pybind11_FOUND AND Python3_Development.Module_FOUND)
    add_subdirectory(python)
    set(GRAINFLOW_PYTHON_BUILT ON)
  else()
    message(STATUS "grainflow: no pybind11 or Python headers: the Python module is not built")
  endif()
endif()

if(GRAINFLOW_WITH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRAINFLOW_WITH_FUZZ)
  add_subdirectory(fuzz)
endif()
