# libFuzzer harness over the input readers (GRAINFLOW_WITH_FUZZ=ON, clang only): the TOML
# configuration (with and without --set overrides), the particle CSV reader with the start-up
# checks, and a few steps of a tiny simulation built from the fuzzed configuration. Everything
# that links grainflow_flags is instrumented for coverage and built with ASan + UBSan; any
# exception other than grainflow::Error is a crash. Run it with tools/fuzz.sh SECONDS.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GRAINFLOW_WITH_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++), not ${CMAKE_CXX_COMPILER_ID}")
endif()
set(_san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_compile_options(grainflow_flags INTERFACE -fsanitize=fuzzer-no-link ${_san})
target_link_options(grainflow_flags INTERFACE ${_san})

add_executable(grainflow_fuzz_input fuzz_input.cpp)
target_link_libraries(grainflow_fuzz_input PRIVATE grainflow::app grainflow_flags)
target_compile_options(grainflow_fuzz_input PRIVATE -fsanitize=fuzzer)
target_link_options(grainflow_fuzz_input PRIVATE -fsanitize=fuzzer)
