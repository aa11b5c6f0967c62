# grainflow_vtk (grainflow::vtk): VTK XML / ParaView (.vtp, .vti, .pvd) output of frames; part of
# the io layer (it includes engine/io/frame.hpp and the core's atomic file writer).
# Debian 12: needs libvtk9-dev (which conflicts with python3-paraview, see tests/vtk).
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel CommonExecutionModel CommonMisc IOCore IOXML)

grainflow_layer(grainflow_vtk vtk vtk_series.cpp)
target_link_libraries(grainflow_vtk
  PUBLIC grainflow_core
  PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::CommonMisc VTK::IOCore VTK::IOXML)
