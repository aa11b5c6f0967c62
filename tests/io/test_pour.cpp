// The poured start (issue 15): gravitational deposition by steepest descent (Visscher &
// Bolsterli, Nature 239, 504 (1972)) places disks that never overlap and are each held by the
// floor, or by two supports placed before them (two disks, or a disk and a wall); the settled
// bed's packing fraction against an independent quadrature; the strobe rows at their phase.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "engine/io/deposit.hpp"
#include "engine/io/setup.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

const char* poured_box = R"(
[simulation]
steps = 10
integrator = "verlet"
[particles]
count = 400
radius = 1.0
polydispersity = 0.05
density = 0.3183098861837907
layout = "poured"
seed = 7
intruder_factor = 3.0
[material]
kn = 1000.0
kt = 750.0
damping = 1.0
friction = 0.5
[box]
width = 30.0
height = 200.0
top = false
[gravity]
vector = [0.0, -1.0]
)";

}  // namespace

TEST_CASE("deposition: no overlaps, every disk held by the floor or two earlier supports", "[pour][unit]") {
  const double width = 30.0;
  Deposit pile(width, 1.05);
  pile.place_at(0.5 * width, 3.15);
  std::uint64_t s = 12345;
  auto u01 = [&] {  // a small LCG: the test does not depend on the generator of the layout
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(s >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 600; ++i) {
    const double r = 1.0 + 0.05 * (2 * u01() - 1);
    pile.drop(r + (width - 2 * r) * u01(), r);
  }
  const auto& d = pile.disks();
  REQUIRE(d.size() == 601);
  const double tol = 1e-9;
  for (std::size_t i = 0; i < d.size(); ++i) {
    CHECK(d[i].y - d[i].r >= -tol);
    CHECK(d[i].x - d[i].r >= -tol);
    CHECK(d[i].x + d[i].r <= width + tol);
    const bool floor = std::abs(d[i].y - d[i].r) < tol;
    // Contact normals (support -> centre) of the disks placed before it and of the side walls.
    std::vector<std::array<double, 2>> n;
    if (std::abs(d[i].x - d[i].r) < tol) n.push_back({1.0, 0.0});
    if (std::abs(d[i].x + d[i].r - width) < tol) n.push_back({-1.0, 0.0});
    for (std::size_t j = 0; j < d.size(); ++j) {
      if (j == i) continue;
      const double dist = std::hypot(d[i].x - d[j].x, d[i].y - d[j].y);
      CHECK(dist >= d[i].r + d[j].r - tol);  // no overlap
      if (j < i && dist < d[i].r + d[j].r + tol) n.push_back({(d[i].x - d[j].x) / dist, (d[i].y - d[j].y) / dist});
    }
    if (i == 0 || floor) continue;
    // Held without friction: the weight is a non-negative sum of two contact normals,
    // (0, 1) = a n_p + b n_q (a, b >= 0), for some pair p, q.
    bool held = false;
    for (std::size_t p = 0; p < n.size(); ++p)
      for (std::size_t q = p + 1; q < n.size(); ++q) {
        const double det = n[p][0] * n[q][1] - n[p][1] * n[q][0];
        if (std::abs(det) < 1e-12) continue;
        const double a = -n[q][0] / det, b = n[p][0] / det;
        held = held || (a >= -1e-9 && b >= -1e-9);
      }
    INFO("disk " << i << " at (" << d[i].x << ", " << d[i].y << ") with " << n.size() << " contacts");
    CHECK(held);
  }
}

TEST_CASE("poured layout: the seed changes the pour, the same seed repeats it", "[pour][unit]") {
  const Config a = testkit::config(poured_box);
  const Config b = testkit::config(poured_box, {"particles.seed=8"});
  const Particles<2> pa = make_particles(a), pa2 = make_particles(a), pb = make_particles(b);
  REQUIRE(pa.size() == 401);
  CHECK(pa.type[400] == ParticleType::intruder);
  CHECK(pa.x[400].x() == 15.0);
  CHECK(pa.x[400].y() == pa.radius[400]);  // resting on the floor
  bool same = true, differ = false;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    same = same && pa.x[i] == pa2.x[i];
    differ = differ || pa.x[i] != pb.x[i];
  }
  CHECK(same);
  CHECK(differ);
  validate_particles(pa, a);  // inside the box, no overlap beyond the start tolerance
}

TEST_CASE("settled bed: packing fraction against a quadrature of the disks in the band", "[pour][unit]") {
  // Measured at step 0 (no settle stage, strobe on): the band is [2 d, h95 - 2 d] above the floor.
  const Config c = testkit::config(poured_box, {"observe.strobe_phase=0.0", "shaking.gamma=1.2", "shaking.period=10.0",
                                                "particles.intruder_factor=0"});
  auto sim = testkit::simulation(c);
  REQUIRE(sim->measure_bed_if_due());
  const BedStats& b = sim->bed();
  const auto& p = sim->particles();
  double dsum = 0.0;
  std::vector<double> h;
  for (std::size_t i = 0; i < p.size(); ++i) {
    dsum += 2 * p.radius[i];
    h.push_back(p.x[i].y());
  }
  const double d = dsum / static_cast<double>(p.size());
  std::sort(h.begin(), h.end());
  const double h95 = h[static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(h.size()))) - 1];
  CHECK(b.surface_height == Approx(h95 / d).epsilon(1e-12));
  const double lo = 2 * d, hi = h95 - 2 * d;
  // Midpoint quadrature of the union of the (non-overlapping) disks over the band.
  const int nx = 600, ny = 1600;
  long inside = 0;
  for (int ix = 0; ix < nx; ++ix)
    for (int iy = 0; iy < ny; ++iy) {
      const double x = 30.0 * (ix + 0.5) / nx, y = lo + (hi - lo) * (iy + 0.5) / ny;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const double dx = x - p.x[i].x(), dy = y - p.x[i].y();
        if (dx * dx + dy * dy < p.radius[i] * p.radius[i]) {
          ++inside;
          break;
        }
      }
    }
  const double quad = static_cast<double>(inside) / (static_cast<double>(nx) * ny);
  CHECK(b.packing_fraction == Approx(quad).margin(2e-3));
  CHECK(b.packing_fraction > 0.75);  // a random pour of disks, far above the lattice gaps
  CHECK(b.coordination == Approx(2.0 * static_cast<double>(sim->count_contacts()) / 400.0));
  CHECK(!sim->measure_bed_if_due());  // once
}

TEST_CASE("strobe rows: one per cycle, the first step at or after the phase", "[pour][unit]") {
  const Config c = testkit::config(poured_box, {"observe.strobe_phase=0.25", "shaking.gamma=1.2", "shaking.period=2.0",
                                                "shaking.start_steps=50", "shaking.start_phase=0.75"});
  auto sim = testkit::simulation(c);
  const double dt = sim->derived().dt, period = sim->derived().period;
  const double dphase = dt / period;
  std::vector<StrobeRow> rows;
  StrobeRow r;
  if (sim->sample_strobe(r)) rows.push_back(r);
  for (int s = 0; s < 2000; ++s) {
    sim->step();
    if (sim->sample_strobe(r)) {
      rows.push_back(r);
      const auto& p = sim->particles();
      const double floor = sim->box().floor_y(sim->time());
      double dsum = 0;
      for (std::size_t i = 0; i + 1 < p.size(); ++i) dsum += 2 * p.radius[i];
      const double d = dsum / static_cast<double>(p.size() - 1);
      CHECK(r.intruder_height == Approx((p.x.back().y() - floor) / d).epsilon(1e-12));
      CHECK(r.intruder_depth == Approx(r.surface_height - r.intruder_height).epsilon(1e-12));
    }
  }
  const double t0 = 50 * dt;
  INFO("dt " << dt << " period " << period << " rows " << rows.size());
  const long expect = static_cast<long>(std::floor((2000 * dt - t0) / period - 0.5)) + 1;
  REQUIRE(expect >= 3);
  REQUIRE(static_cast<long>(rows.size()) >= expect - 1);  // the last one may fall on either side
  REQUIRE(static_cast<long>(rows.size()) <= expect + 1);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    CHECK(rows[k].cycle == static_cast<long>(k));
    // Half a period after the start (phase 0.75 -> 0.25), then every period.
    const double due = t0 + (0.5 + static_cast<double>(k)) * period;
    CHECK(rows[k].time >= due - 1e-9);
    CHECK(rows[k].time < due + dt + 1e-9);
    CHECK(rows[k].phase >= 0.25 - 1e-9);
    CHECK(rows[k].phase < 0.25 + dphase + 1e-9);
  }
}

TEST_CASE("strobe field: a bed moving as a whole transports nothing (bed frame)", "[pour][unit]") {
  // Free disks, no gravity, no walls, no contacts, all with the velocity (u, v): between two
  // strobes every disk moves by (u, v) T. In the frame of the bed's centre of mass (what the
  // field is measured in) the vertical part is the bed's lift, not transport: v_y = 0 in every
  // bin; the horizontal drift u stays. (In the floor frame v_y would be v.)
  Config c = default_config();
  c.box.walls = {false, false, false, false};
  c.gravity = {0.0, 0.0};
  c.box.width = 20.0;
  c.box.height = 40.0;
  c.simulation.integrator = IntegratorKind::verlet;
  c.shaking.amplitude = 0.5;
  c.shaking.period = 2.0;
  c.observe.strobe_phase = 0.0;
  c.observe.convection_nx = 4;
  c.observe.convection_ny = 8;
  const double u = 0.01, v = 0.05;
  Particles<2> p;
  for (int k = 0; k < 24; ++k)
    p.add(Vec<2>(2.0 + 3.0 * (k % 6), 8.0 + 3.0 * (k / 6)), Vec<2>(u, v), 0.0, 0.5 + 0.01 * k, 1.0,
          ParticleType::grain);
  SimulationT<2> sim(c, std::move(p));
  StrobeRow r;
  int rows = 0;
  const long steps = static_cast<long>(std::ceil(5.0 * 2.0 / sim.derived().dt));
  for (long s = 0; s < steps; ++s) {
    sim.step();
    sim.measure_bed_if_due();
    if (sim.sample_strobe(r)) ++rows;
  }
  REQUIRE(rows >= 4);
  const auto& f = sim.strobe_field();
  double samples = 0.0, sum_vx = 0.0;
  for (std::size_t b = 0; b < f.count.size(); ++b) {
    INFO("bin " << b << " vy " << f.vy[b] << " count " << f.count[b]);
    CHECK(std::abs(f.vy[b]) <= 1e-9 * f.count[b]);  // rounding of the moves (v = 0.05)
    sum_vx += f.vx[b];
    samples += f.count[b];
  }
  REQUIRE(samples >= 24.0 * 3);
  // The strobes fall on steps: each interval is the period to within a step.
  CHECK(sum_vx / samples == Approx(u).epsilon(2.0 * sim.derived().dt / 2.0));
}
