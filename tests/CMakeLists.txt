# Catch2 v2 tests. Labels: `unit` (default suite), `long` (long physics runs; CI runs them in a
# short form with GRAINFLOW_SHORT=1), `tsan` (the subset run under ThreadSanitizer), `mpi`
# (mpirun runs of the MPI backend; not under the sanitizers, whose runs take `unit` and `tsan`).
add_library(grainflow_catch_main STATIC catch_main.cpp)
target_compile_features(grainflow_catch_main PUBLIC cxx_std_20)
target_link_libraries(grainflow_catch_main PRIVATE grainflow_flags)

# Test helpers shared by the C++ tests (build configs in memory, run N steps).
add_library(grainflow_testkit INTERFACE)
target_include_directories(grainflow_testkit INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grainflow_testkit INTERFACE grainflow::app grainflow_catch_main grainflow_flags)

# The folders mirror the layers (core, physics, engine, io with vtk), then system tests.
add_subdirectory(core)
add_subdirectory(physics)
add_subdirectory(engine)
add_subdirectory(io)
add_subdirectory(app)
add_subdirectory(vtk)
add_subdirectory(system)
add_subdirectory(parallel)
add_subdirectory(reliability)
add_subdirectory(bne)
add_subdirectory(bench)
add_subdirectory(layers)
add_subdirectory(python)
add_subdirectory(mpi)
