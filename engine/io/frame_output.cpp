// FrameOutput on top of the VTK series writers.
#include "engine/io/frame_output.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/math.hpp"
#include "engine/io/vtk/vtk_series.hpp"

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

namespace {

// name.csv and name.vti of a field on the convection grid.
void write_field(const std::string& dir, const ConvectionField& f, const std::string& name) {
  const std::size_t cells = f.count.size();
  std::vector<double> vx(cells, 0.0), vy(cells, 0.0);
  std::string csv = "ix,iy,x,y,vx,vy,samples\n";
  char buf[256];
  for (std::size_t c = 0; c < cells; ++c) {
    if (f.count[c] > 0) {
      vx[c] = f.vx[c] / f.count[c];
      vy[c] = f.vy[c] / f.count[c];
    }
    const int ix = static_cast<int>(c % static_cast<std::size_t>(f.nx)),
              iy = static_cast<int>(c / static_cast<std::size_t>(f.nx));
    const int n = std::snprintf(buf, sizeof buf, "%d,%d,%.6g,%.6g,%.9g,%.9g,%.0f\n", ix, iy, f.x0 + (ix + 0.5) * f.dx,
                                f.y0 + (iy + 0.5) * f.dy, vx[c], vy[c], f.count[c]);
    csv.append(buf, static_cast<std::size_t>(n));
  }
  write_file_atomically(dir + "/" + name + ".csv", csv);
  try {
    write_velocity_field_vti(dir + "/" + name + ".vti", f.nx, f.ny, f.x0, f.y0, f.dx, f.dy, vx, vy, f.count);
  } catch (const std::exception& e) {
    throw IoError(e.what());
  }
}

}  // namespace

template <int D>
void write_convection(const std::string& dir, const SimulationT<D>& sim) {
  write_field(dir, sim.convection(), "convection");
}

template <int D>
void write_strobe_field(const std::string& dir, const SimulationT<D>& sim) {
  write_field(dir, sim.strobe_field(), "strobe_field");
}

template <int D>
Frame make_frame(const SimulationT<D>& sim) {
  sim.require_current("a VTK frame");
  Frame fr;
  fr.step = sim.step_count();
  fr.time = sim.time();
  const auto& p = sim.particles();
  const std::size_t n = p.size();
  auto& g = fr.grains;
  g.id.resize(n);
  g.position.resize(n);
  g.radius = p.radius;
  g.velocity.resize(n);
  g.angular_velocity.resize(n);
  g.force.resize(n);
  g.coordination.assign(n, 0);
  g.type.resize(n);
  auto three = [](const Vec<D>& a) {
    std::array<double, 3> o{0.0, 0.0, 0.0};
    for (int c = 0; c < D; ++c) o[static_cast<std::size_t>(c)] = a[c];
    return o;
  };
  const auto& wall_active = sim.wall_contacts();
  for (std::size_t i = 0; i < n; ++i) {
    g.id[i] = static_cast<std::int64_t>(i);
    g.position[i] = three(p.x[i]);
    g.velocity[i] = three(p.v[i]);
    if constexpr (D == 2)
      g.angular_velocity[i] = {0.0, 0.0, p.w[i]};
    else
      g.angular_velocity[i] = {p.w[i][0], p.w[i][1], p.w[i][2]};
    g.force[i] = three(p.f[i]);
    g.type[i] = static_cast<std::uint8_t>(p.type[i]);
    g.coordination[i] = __builtin_popcount(wall_active[i]);
  }
  if constexpr (D == 2)
    g.angle = p.q;
  else
    g.orientation = p.orientation;
  // Love-Weber stress of each grain, sigma = (1/V) sum_c r_c (x) f_c over its contacts (grain and
  // wall), r_c from the centre to the contact point, f_c the force on the grain; V = pi r^2 (2D,
  // per unit thickness) or 4/3 pi r^3. Row-major sigma_ab = (1/V) sum r_a f_b; tension positive
  // (a compressed grain has a negative trace). Contact point: r_i - delta/2 from each centre
  // along the line of centres; on the wall plane for a wall contact.
  g.stress.assign(n, std::array<double, 9>{});
  auto add_stress = [&](std::size_t i, const Vec<D>& r, const Vec<D>& f) {
    for (int a = 0; a < D; ++a)
      for (int b = 0; b < D; ++b) g.stress[i][static_cast<std::size_t>(3 * a + b)] += r[a] * f[b];
  };
  const auto& l = sim.pairs();
  const bool forces = l.force.size() == l.slots();
  if (l.fn.size() != l.slots())
    throw std::logic_error(
        "make_frame: the simulation keeps no contact forces (output.vtk = false; call "
        "SimulationT::keep_contact_forces first)");
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      if (!l.active[k]) continue;
      const std::uint32_t j = l.partner[k];
      ++g.coordination[i];
      ++g.coordination[j];
      const Vec<D> d = p.x[i] - p.x[j];
      const double dist = std::sqrt(d.squaredNorm());
      const double overlap = p.radius[i] + p.radius[j] - dist;
      fr.contacts.i.push_back(static_cast<std::int32_t>(i));
      fr.contacts.j.push_back(static_cast<std::int32_t>(j));
      fr.contacts.normal_force.push_back(l.fn[k]);
      fr.contacts.tangential_force.push_back(std::sqrt(l.ft2[k]));
      fr.contacts.overlap.push_back(overlap);
      fr.contacts.sliding.push_back(l.sliding[k]);
      fr.contacts.branch.push_back(three(-d));
      if (!forces || !(dist > 0)) continue;
      const Vec<D> nrm = d / dist;  // from j to i
      const Vec<D> f = l.force[k];  // on i
      const Vec<D> fn = l.fn[k] * nrm;
      fr.contacts.force.push_back(three(f));
      fr.contacts.normal_force_vector.push_back(three(fn));
      fr.contacts.tangential_force_vector.push_back(three(f - fn));
      add_stress(i, -(p.radius[i] - 0.5 * overlap) * nrm, f);
      add_stress(j, (p.radius[j] - 0.5 * overlap) * nrm, -f);
    }
  if (!forces) {
    fr.contacts.force.clear();
    fr.contacts.normal_force_vector.clear();
    fr.contacts.tangential_force_vector.clear();
  }
  constexpr int W = SimulationT<D>::walls;
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < W; ++w) {
      if (!(wall_active[i] >> w & 1)) continue;
      const Wall<D>& wall = sim.wall(w);
      const double dist = (p.x[i] - wall.point).dot(wall.normal);
      Vec<D> f = Vec<D>::Zero();
      const double* wf = sim.wall_force_of(i);
      for (int c = 0; c < D; ++c) f[c] = wf[static_cast<std::size_t>(D) * static_cast<std::size_t>(w) + c];
      const double fnorm = f.dot(wall.normal);
      auto& wc = fr.wall_contacts;
      wc.point.push_back(three(p.x[i] - dist * wall.normal));
      wc.grain.push_back(static_cast<std::int32_t>(i));
      wc.wall.push_back(w);
      wc.force.push_back(three(f));
      wc.normal_force.push_back(fnorm);
      wc.tangential_force.push_back(std::sqrt((f - fnorm * wall.normal).squaredNorm()));
      wc.overlap.push_back(p.radius[i] - dist);
      add_stress(i, -dist * wall.normal, f);
    }
  for (std::size_t i = 0; i < n; ++i) {
    const double r = p.radius[i];
    const double volume = D == 2 ? pi * r * r : 4.0 / 3.0 * pi * r * r * r;
    for (double& s : g.stress[i]) s /= volume;
  }
  const auto& box = sim.box();
  const double y0 = box.floor_y(sim.time()), w = box.width, h = box.height;
  const double dz = D == 3 ? box.depth : 0.0;
  auto seg = [&](int id, double ax, double ay, double az, double bx, double by, double bz) {
    fr.box.a.push_back({ax, ay, az});
    fr.box.b.push_back({bx, by, bz});
    fr.box.wall.push_back(id);
  };
  // The outline in the x-y plane (2D); in 3D the cuboid's edges: the bottom and top faces'
  // with their wall, the vertical ones with the side wall at x = 0 or x = width.
  const double faces[2] = {0.0, dz};
  for (int face = 0; face < (D == 3 ? 2 : 1); ++face) {
    const double z = faces[face];
    if (box.enabled[wall_bottom]) seg(wall_bottom, 0, y0, z, w, y0, z);
    if (box.enabled[wall_top]) seg(wall_top, 0, y0 + h, z, w, y0 + h, z);
    if (box.enabled[wall_left]) seg(wall_left, 0, y0, z, 0, y0 + h, z);
    if (box.enabled[wall_right]) seg(wall_right, w, y0, z, w, y0 + h, z);
  }
  if constexpr (D == 3)
    for (double x : {0.0, w}) {
      if (box.enabled[wall_bottom]) seg(wall_bottom, x, y0, 0, x, y0, dz);
      if (box.enabled[wall_top]) seg(wall_top, x, y0 + h, 0, x, y0 + h, dz);
    }
  return fr;
}

template void write_convection(const std::string&, const SimulationT<2>&);
template void write_convection(const std::string&, const SimulationT<3>&);
template void write_strobe_field(const std::string&, const SimulationT<2>&);
template void write_strobe_field(const std::string&, const SimulationT<3>&);
template Frame make_frame(const SimulationT<2>&);
template Frame make_frame(const SimulationT<3>&);

}  // namespace grainflow::io
