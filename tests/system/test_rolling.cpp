// Rolling resistance (issue 16), against the energy balance of a disk rolling without slip on a
// flat floor: its kinetic energy (3/4) m v0^2 (translation plus rotation, I = m r^2 / 2) is
// dissipated by the couple mu_r r F_n = mu_r r m g over the rolled angle s / r, so it stops
// after s = 3 v0^2 / (4 mu_r g) (Ai et al., Powder Technol. 206 (2011), eq. 12 for a sphere's
// 7 v0^2 / (10 mu_r g)); within 2 %, on every backend. And a disk at rest stays at rest (the
// regularisation keeps the couple from reversing the rotation: no chatter). The EPSD law
// (elastic-plastic spring-dashpot, Ai et al. model C) the same, plus a disk on an incline: it
// stays at rest when tan(theta) < mu_r (the spring holds the couple m g r sin(theta) <= mu_r r m g
// cos(theta) after a wind-up of m g r sin(theta) / k_r).
#include <catch2/catch.hpp>

#include <cmath>

#include "testkit.hpp"

using namespace grainflow;

namespace {

std::unique_ptr<Simulation> rolling_disk(double mu_r, double v0, const std::string& backend,
                                         const std::string& law = "linear-rolling",
                                         std::vector<std::string> extra = {}) {
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("material.rolling_friction=" + std::to_string(mu_r));
  ov.push_back("material.law=\"" + law + "\"");
  for (auto& e : extra) ov.push_back(e);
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

// Steps until the disk's velocity falls to `still` (after at least 100 steps); the distance rolled,
// checked against 3 v0^2 / (4 mu_r g) (g = 1) within 2 %.
double roll_to_rest(Simulation& sim, double mu_r, double v0, double still, const std::string& what) {
  const double x0 = sim.particles().x[0].x();
  long s = 0;
  while (s < 400000 && (s < 100 || std::abs(sim.particles().v[0].x()) > still)) {
    sim.step();
    ++s;
  }
  const double distance = sim.particles().x[0].x() - x0;
  INFO(what << ": mu_r = " << mu_r << ": stopped after " << distance << " (formula " << 0.75 * v0 * v0 / mu_r << ") in "
            << s << " steps");
  CHECK(distance == Approx(0.75 * v0 * v0 / mu_r).epsilon(0.02));
  return distance;
}

}  // namespace

TEST_CASE("rolling resistance: a rolling disk stops after 3 v0^2 / (4 mu_r g)", "[physics][rolling]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  for (double mu_r : {0.05, 0.1, 0.2}) {
    const double v0 = 1.0;
    auto sim = rolling_disk(mu_r, v0, backend);
    const double x0 = sim->particles().x[0].x();
    const double distance = roll_to_rest(*sim, mu_r, v0, 1e-9, backend);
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

TEST_CASE("EPSD rolling resistance: a rolling disk stops after 3 v0^2 / (4 mu_r g), then rests", "[physics][rolling]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  for (double mu_r : {0.05, 0.1, 0.2}) {
    const double v0 = 1.0;
    auto sim = rolling_disk(mu_r, v0, backend, "linear-epsd");
    const double x0 = sim->particles().x[0].x();
    const double distance = roll_to_rest(*sim, mu_r, v0, 1e-6, backend);
    // The spring then gives back its elastic wind-up, the angle M_max / k_r = m g / (2.25 kn mu_r
    // r) at the cap (R* = r on a wall), damped, and holds the disk.
    for (int k = 0; k < 40000; ++k) sim->step();
    const double r = 0.5, m = sim->particles().mass[0];
    const double back = r * m * 1.0 / (2.25 * 1000.0 * mu_r * r);
    CHECK(std::abs(sim->particles().w[0]) < 1e-6);
    CHECK(std::abs(sim->particles().x[0].x() - x0 - distance) < 1.5 * back);
  }
}

TEST_CASE("EPSD rolling resistance on an incline: held below tan(theta) = mu_r by the spring's wind-up",
          "[physics][rolling]") {
  // Held: the couple m g r sin(theta) winds the rolling spring to theta_r = m g r sin(theta) / k_r,
  // k_r = 2.25 kn mu_r^2 r^2 (R* = r on a wall), and the disk rolls back no further than r theta_r.
  const double mu_r = 0.1, tan_theta = 0.5 * mu_r;
  const double theta = std::atan(tan_theta);
  const std::string g =
      "gravity.vector=[" + std::to_string(std::sin(theta)) + ", " + std::to_string(-std::cos(theta)) + "]";
  auto sim = rolling_disk(mu_r, 0.0, "serial", "linear-epsd", {g});
  const double x0 = sim->particles().x[0].x();
  const long steps = static_cast<long>(std::lround(4.0 / sim->derived().dt));
  for (long k = 0; k < steps; ++k) sim->step();
  const double r = 0.5, m = sim->particles().mass[0];
  const double windup = r * (m * std::sin(theta) * r) / (2.25 * 1000.0 * mu_r * mu_r * r * r);
  const double moved = sim->particles().x[0].x() - x0;
  INFO("moved " << moved << ", the spring's wind-up " << windup);
  CHECK(std::abs(moved) == Approx(windup).epsilon(0.1));
  CHECK(std::abs(sim->particles().v[0].x()) < 1e-3);  // held, rocking on its spring (eta_r 0.3)
}
