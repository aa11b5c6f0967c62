// FrameOutput on top of the VTK series writers.
#include "engine/io/frame_output.hpp"

#include <cstdio>

#include "engine/errors.hpp"
#include "engine/io/text_output.hpp"
#include "engine/io/vtk/vtk_series.hpp"
#include "engine/simulation.hpp"

namespace grainflow::io {
namespace {

class VtkFrameOutput final : public FrameOutput {
 public:
  VtkFrameOutput(SeriesWriter w) : writer_(std::move(w), 2) {}
  void submit(Frame&& f) override {
    if (writer_.failed()) throw IoError(writer_.error());
    writer_.submit(std::move(f));
  }
  void finish() override {
    try {
      writer_.finish();
    } catch (const std::exception& e) {
      throw IoError(e.what());
    }
  }

 private:
  AsyncSeriesWriter writer_;
};

}  // namespace

std::unique_ptr<FrameOutput> make_frame_output(const std::string& dir, const OutputConfig& o, bool resume, double t0) {
  SeriesOptions opt;
  opt.write_contacts = o.contacts;
  SeriesWriter w(dir, opt);
  if (resume) w.resume_after(t0);
  return std::make_unique<VtkFrameOutput>(std::move(w));
}

void write_convection(const std::string& dir, const Simulation& sim) {
  const auto& f = sim.convection();
  const std::size_t cells = f.count.size();
  std::vector<double> vx(cells, 0.0), vy(cells, 0.0);
  std::string csv = "ix,iy,x,y,vx,vy,samples\n";
  char buf[256];
  for (std::size_t c = 0; c < cells; ++c) {
    if (f.count[c] > 0) {
      vx[c] = f.vx[c] / f.count[c];
      vy[c] = f.vy[c] / f.count[c];
    }
    const int ix = static_cast<int>(c % static_cast<std::size_t>(f.nx)), iy = static_cast<int>(c / static_cast<std::size_t>(f.nx));
    const int n = std::snprintf(buf, sizeof buf, "%d,%d,%.6g,%.6g,%.9g,%.9g,%.0f\n", ix, iy, f.x0 + (ix + 0.5) * f.dx,
                                f.y0 + (iy + 0.5) * f.dy, vx[c], vy[c], f.count[c]);
    csv.append(buf, static_cast<std::size_t>(n));
  }
  write_atomically(dir + "/convection.csv", csv);
  try {
    write_velocity_field_vti(dir + "/convection.vti", f.nx, f.ny, f.x0, f.y0, f.dx, f.dy, vx, vy, f.count);
  } catch (const std::exception& e) {
    throw IoError(e.what());
  }
}

}  // namespace grainflow::io
