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

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(OpenMP REQUIRED)
find_package(Threads REQUIRED)

# Bit-identical results across backends and force modes: no FMA contraction, no fast-math.
add_library(grainflow_flags INTERFACE)
# -ffp-contract=off: no FMA contraction, so every build rounds alike (bit-identical results).
# -fno-math-errno: sqrt becomes one instruction (no errno branch); grainflow never reads errno.
target_compile_options(grainflow_flags INTERFACE -ffp-contract=off -fno-math-errno -Wall -Wextra)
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

add_subdirectory(engine/io/vtk)

add_library(grainflow_core STATIC
  engine/config.cpp
  engine/executor.cpp
  engine/kernels.cpp
  engine/pair_list.cpp
  engine/simulation.cpp
  engine/step_runner.cpp
  engine/setup.cpp
  engine/run.cpp
  engine/io/text_output.cpp
  engine/io/checkpoint.cpp
  engine/io/frame_output.cpp
  algorithms/detection/all_pairs.cpp
  algorithms/detection/cells.cpp
)
add_library(grainflow::core ALIAS grainflow_core)
target_include_directories(grainflow_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(grainflow_core PUBLIC EIGEN_MPL2_ONLY)
target_link_libraries(grainflow_core
  PUBLIC Eigen3::Eigen TBB::tbb OpenMP::OpenMP_CXX Threads::Threads grainflow_flags
  PRIVATE grainflow::vtk)
target_link_libraries(grainflow_vtk PRIVATE grainflow_flags)

add_executable(grainflow tools/grainflow_main.cpp)
target_link_libraries(grainflow PRIVATE grainflow::core)

if(GRAINFLOW_WITH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRAINFLOW_WITH_FUZZ)
  add_subdirectory(fuzz)
endif()
