# Engine units: tangential history across rebuilds, the D = 3 instantiation.
add_executable(test_engine test_history.cpp test_dimension.cpp test_domains.cpp)
target_link_libraries(test_engine PRIVATE grainflow_testkit)
target_compile_definitions(test_engine PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME engine COMMAND test_engine)
set_tests_properties(engine PROPERTIES LABELS "unit;tsan")
