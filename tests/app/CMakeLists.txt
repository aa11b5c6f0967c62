# The app layer: the command line.
add_executable(test_app test_cli.cpp)
target_link_libraries(test_app PRIVATE grainflow_testkit)
target_compile_definitions(test_app PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME app COMMAND test_app)
set_tests_properties(app PROPERTIES LABELS "unit;tsan")
