// Rolling resistance (issue 16), against the energy balance of a disk rolling without slip on a
// flat floor: its kinetic energy (3/4) m v0^2 (translation plus rotation, I = m r^2 / 2) is
// dissipated by the couple mu_r r F_n = mu_r r m g over the rolled angle s / r, so it stops
// after s = 3 v0^2 / (4 mu_r g) (Ai et al., Powder Technol. 206 (2011), eq. 12 for a sphere's
// 7 v0^2 / (10 mu_r g)); within 2 %, on every backend. And a disk at rest stays at rest (the
// regularisation keeps the couple from reversing the rotation: no chatter).
#include <catch2/catch.hpp>

#include <cmath>

#include "testkit.hpp"

using namespace grainflow;

namespace {

std::unique_ptr<Simulation> rolling_disk(double mu_r, double v0, const std::string& backend) {
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("material.rolling_friction=" + std::to_string(mu_r));
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 100.0
height = 10.0
[material]
law = "linear-rolling"
kn = 1000.0
friction = 0.5
)",
                                   ov);
  Particles<2> p;
  const double r = 0.5;
  p.add(Vec<2>(5.0, r), Vec<2>(v0, 0.0), -v0 / r, r, c.particles.density, ParticleType::grain);
  return testkit::simulation(c, std::move(p));
}

}  // namespace

TEST_CASE("rolling resistance: a rolling disk stops after 3 v0^2 / (4 mu_r g)", "[physics][rolling]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  for (double mu_r : {0.05, 0.1, 0.2}) {
    const double v0 = 1.0;
    auto sim = rolling_disk(mu_r, v0, backend);
    const double x0 = sim->particles().x[0].x();
    long s = 0;
    while (s < 400000 && (s < 100 || std::abs(sim->particles().v[0].x()) > 1e-9)) {
      sim->step();
      ++s;
    }
    const double distance = sim->particles().x[0].x() - x0;
    INFO(backend << ": mu_r = " << mu_r << ": stopped after " << distance << " (formula " << 0.75 * v0 * v0 / mu_r
                 << ") in " << s << " steps");
    CHECK(distance == Approx(0.75 * v0 * v0 / mu_r).epsilon(0.02));
    // At rest it stays at rest: no chatter of the spin.
    for (int k = 0; k < 2000; ++k) sim->step();
    CHECK(std::abs(sim->particles().w[0]) < 1e-9);
    CHECK(std::abs(sim->particles().x[0].x() - x0 - distance) < 1e-6);
  }
}

TEST_CASE("rolling resistance: without it the disk rolls on", "[physics][rolling]") {
  auto sim = rolling_disk(0.0, 1.0, "serial");
  for (int k = 0; k < 3000; ++k) sim->step();
  CHECK(sim->particles().v[0].x() == Approx(1.0).epsilon(1e-3));
}
