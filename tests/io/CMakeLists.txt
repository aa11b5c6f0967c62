# io: the configuration reader and writer, the particle files, frames, the poured start.
add_executable(test_io test_config.cpp test_csv.cpp test_frame.cpp test_pour.cpp)
target_link_libraries(test_io PRIVATE grainflow_testkit)
add_test(NAME io COMMAND test_io)
set_tests_properties(io PROPERTIES LABELS "unit;tsan")

# Files that explain themselves: config.toml re-runs, grainflow config, relative particle
# files, JSON escaping, resume's message, the last frame (real runs, stdlib Python).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME io_files COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_files.py $<TARGET_FILE:grainflow>
                               ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/files)
set_tests_properties(io_files PROPERTIES LABELS "unit" TIMEOUT 300)
