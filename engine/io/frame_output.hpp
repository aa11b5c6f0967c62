// VTK frame output of a run: hands snapshots to a background writer so the step loop never
// waits for the disk, and writes the convection field at the end.
#pragma once

#include <memory>
#include <string>

#include "engine/io/vtk/frame.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow::io {

class FrameOutput {
 public:
  virtual ~FrameOutput() = default;
  virtual void submit(Frame&& f) = 0;  // returns at once unless two frames are still queued
  virtual void finish() = 0;           // waits for the writer; throws IoError on a failed write
};

// resume: keep the frames of the existing collections up to time t0.
std::unique_ptr<FrameOutput> make_frame_output(const std::string& dir, const OutputConfig& o, bool resume, double t0);

// A snapshot of the simulation's current state for the writers (3 components, z = 0 in 2D).
template <int D>
Frame make_frame(const SimulationT<D>& sim);

// Mean grain velocity (box frame) per bin: convection.vti and convection.csv.
template <int D>
void write_convection(const std::string& dir, const SimulationT<D>& sim);
// Mean displacement per shaking period from one strobe to the next, binned where it started
// (box frame, heights from the floor): strobe_field.vti and strobe_field.csv.
template <int D>
void write_strobe_field(const std::string& dir, const SimulationT<D>& sim);

}  // namespace grainflow::io
