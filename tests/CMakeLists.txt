# Catch2 v2 tests; physics against formulas, detector and backend equivalence, I/O, CLI.
add_library(grainflow_catch_main STATIC catch_main.cpp)
target_include_directories(grainflow_catch_main PUBLIC /usr/include)

add_subdirectory(vtk)
