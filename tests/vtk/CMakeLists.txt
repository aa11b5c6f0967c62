# test_vtk (ctest vtk_roundtrip): grainflow_vtk round trips; vtk_render: headless ParaView
# check of tools/paraview/view_run.py on a short grainflow run (skips without pvbatch, fails
# without it when GRAINFLOW_REQUIRE_RENDER=1, as in CI).
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOXML IOXMLParser)

add_executable(test_vtk test_vtk_series.cpp)
target_link_libraries(test_vtk PRIVATE
  grainflow::vtk grainflow_catch_main grainflow_flags
  VTK::CommonCore VTK::CommonDataModel VTK::IOXML VTK::IOXMLParser)
add_test(NAME vtk_roundtrip COMMAND test_vtk)
set_tests_properties(vtk_roundtrip PROPERTIES LABELS "unit;tsan")

# The rendering test draws a real (short) grainflow run.
add_test(NAME vtk_demo_run
  COMMAND grainflow run ${CMAKE_CURRENT_SOURCE_DIR}/render_run.toml --out ${CMAKE_CURRENT_BINARY_DIR}/demo_run --overwrite --quiet)
set_tests_properties(vtk_demo_run PROPERTIES FIXTURES_SETUP vtk_demo_run LABELS "unit")
add_test(NAME vtk_render
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_render.sh
          ${PROJECT_SOURCE_DIR}/tools/paraview/view_run.py
          ${CMAKE_CURRENT_BINARY_DIR}/demo_run ${CMAKE_CURRENT_BINARY_DIR}/render_out)
# One X server at a time: two `xvfb-run -a` started together can race for a display number.
set_tests_properties(vtk_render PROPERTIES FIXTURES_REQUIRED vtk_demo_run SKIP_RETURN_CODE 77 LABELS "unit"
  RESOURCE_LOCK xvfb)

add_test(NAME vtk_cadence
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_cadence.py $<TARGET_FILE:grainflow> ${CMAKE_CURRENT_BINARY_DIR}/cadence)
set_tests_properties(vtk_cadence PROPERTIES LABELS "unit")

# The same headless render of a 3D run (spheres at their true radius, the cut at mid depth).
add_test(NAME vtk_demo_run_3d
  COMMAND grainflow run ${CMAKE_CURRENT_SOURCE_DIR}/render_run_3d.toml --out ${CMAKE_CURRENT_BINARY_DIR}/demo_run_3d --overwrite --quiet)
set_tests_properties(vtk_demo_run_3d PROPERTIES FIXTURES_SETUP vtk_demo_run_3d LABELS "unit")
add_test(NAME vtk_render_3d
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_render.sh
          ${PROJECT_SOURCE_DIR}/tools/paraview/view_run.py
          ${CMAKE_CURRENT_BINARY_DIR}/demo_run_3d ${CMAKE_CURRENT_BINARY_DIR}/render_out_3d)
set_tests_properties(vtk_render_3d PROPERTIES FIXTURES_REQUIRED vtk_demo_run_3d SKIP_RETURN_CODE 77 LABELS "unit"
  RESOURCE_LOCK xvfb)
