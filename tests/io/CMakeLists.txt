# io: the configuration reader and writer.
add_executable(test_io test_config.cpp)
target_link_libraries(test_io PRIVATE grainflow_testkit)
add_test(NAME io COMMAND test_io)
set_tests_properties(io PROPERTIES LABELS "unit;tsan")
