# A C++ program using an installed grainflow:
#   cmake --install build --prefix P
#   cmake -S samples/cpp -B build-driver -DCMAKE_PREFIX_PATH=P && cmake --build build-driver
cmake_minimum_required(VERSION 3.22)
project(grainflow_driver LANGUAGES CXX)
find_package(grainflow 0.1 REQUIRED)
add_executable(grainflow_driver driver.cpp)
# grainflow::engine is enough to build and step a simulation; grainflow::grainflow (the
# umbrella) adds the config reader, outputs and the run loop.
target_link_libraries(grainflow_driver PRIVATE grainflow::grainflow)
