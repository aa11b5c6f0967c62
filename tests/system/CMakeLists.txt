# System physics against formulas, each on every backend: collisions, incline, conservation.
add_executable(test_system test_spheres.cpp test_collision.cpp test_incline.cpp test_conservation.cpp test_reference_hash.cpp test_hertz.cpp test_rolling.cpp test_walls.cpp test_materials.cpp test_free_fall.cpp)
target_link_libraries(test_system PRIVATE grainflow_testkit)
target_compile_definitions(test_system PRIVATE GRAINFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME system COMMAND test_system)
set_tests_properties(system PROPERTIES LABELS "unit")

# The 3D samples and the materials sample start and step as the README runs them (a few hundred steps each; the full
# runs are ~15 s and ~2-3 min): exit 0 and a summary with dimension 3.
foreach(sample pour_3d brazil_nut_3d hertz_materials)
  add_test(NAME sample_${sample}
    COMMAND grainflow run ${PROJECT_SOURCE_DIR}/samples/${sample}.toml --out ${CMAKE_CURRENT_BINARY_DIR}/sample_${sample}
            --overwrite --quiet --steps 300 --set output.vtk=false)
  set_tests_properties(sample_${sample} PROPERTIES LABELS "unit")
endforeach()
