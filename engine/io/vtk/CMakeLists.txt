# grainflow_vtk (grainflow::vtk): VTK XML / ParaView (.vtp, .vti, .pvd) output of frames.
# Debian 12: needs libvtk9-dev (which conflicts with python3-paraview, see tests/vtk).
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel CommonExecutionModel CommonMisc IOCore IOXML)
find_package(Threads REQUIRED)

add_library(grainflow_vtk STATIC
  vtk_series.cpp
  vtk_series.hpp
)
add_library(grainflow::vtk ALIAS grainflow_vtk)
target_include_directories(grainflow_vtk PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(grainflow_vtk PUBLIC cxx_std_20)
target_link_libraries(grainflow_vtk
  PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::CommonMisc
          VTK::IOCore VTK::IOXML
  PUBLIC Threads::Threads
)
