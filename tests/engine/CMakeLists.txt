# Engine units: configuration, box motion, detectors, tangential history.
add_executable(test_engine test_config.cpp test_box.cpp test_detectors.cpp test_history.cpp)
target_link_libraries(test_engine PRIVATE grainflow_testkit)
add_test(NAME engine COMMAND test_engine)
set_tests_properties(engine PROPERTIES LABELS "unit;tsan")
