# Core vocabulary: the box formula, the hash, the atomic file writer.
add_executable(test_core test_box.cpp test_hash.cpp)
target_link_libraries(test_core PRIVATE grainflow_testkit)
add_test(NAME core COMMAND test_core)
set_tests_properties(core PROPERTIES LABELS "unit;tsan")
