// A disk on an incline (tilted gravity, a floor): rolling without slipping at (2/3) g sin(theta)
// when tan(theta) < 3 mu, sliding at g (sin(theta) - mu cos(theta)) otherwise.
#include <catch2/catch.hpp>

#include <cmath>

#include "testkit.hpp"

using namespace grainflow;

namespace {

struct Motion {
  double accel, alpha, slip;  // slip: |v - omega r| / v at the end
};

Motion roll(double theta_deg, double mu, const std::string& backend, const std::string& integrator) {
  const double th = theta_deg * M_PI / 180.0, g = 1.0;
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("gravity.vector=[" + std::to_string(g * std::sin(th)) + "," + std::to_string(-g * std::cos(th)) + "]");
  ov.push_back("walls.friction=" + std::to_string(mu));
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  const Config c = testkit::config(R"(
[particles]
count = 1
[box]
width = 1000.0
left = false
right = false
)",
                                   ov);
  Particles<2> p;
  const double r = 1.0, m = 1.0;
  const double sink = m * g * std::cos(th) / c.material.wall.kn;  // static overlap
  p.add(Vec<2>(10.0, r - sink), Vec<2>(0, 0), 0.0, r, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  const double dt = sim->derived().dt;
  // Skip the first time unit (the tangential spring loads), then fit the velocity change.
  const long settle = static_cast<long>(1.0 / dt), span = static_cast<long>(10.0 / dt);
  testkit::run(*sim, settle);
  const double v0 = sim->particles().v[0].x(), w0 = sim->particles().w[0];
  testkit::run(*sim, span);
  const double v1 = sim->particles().v[0].x(), w1 = sim->particles().w[0];
  const double T = static_cast<double>(span) * dt;
  return {(v1 - v0) / T, (w1 - w0) / T, std::abs(v1 + w1 * r) / std::abs(v1)};
}

}  // namespace

TEST_CASE("a disk rolls without slipping below tan(theta) = 3 mu", "[physics][incline]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  const double theta = 20.0, mu = 0.5;  // tan 20 = 0.36 < 1.5
  const Motion m = roll(theta, mu, backend, integrator);
  CAPTURE(backend, integrator, m.accel, m.slip);
  CHECK(m.accel == Approx(2.0 / 3.0 * std::sin(theta * M_PI / 180.0)).epsilon(0.01));
  CHECK(m.slip < 0.01);  // v = -omega r (rolling to +x spins clockwise)
}

TEST_CASE("a disk slides above tan(theta) = 3 mu", "[physics][incline]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  const double theta = 30.0, mu = 0.1;  // tan 30 = 0.577 > 0.3
  const double th = theta * M_PI / 180.0;
  const Motion m = roll(theta, mu, backend, integrator);
  CAPTURE(backend, integrator, m.accel, m.alpha);
  CHECK(m.accel == Approx(std::sin(th) - mu * std::cos(th)).epsilon(0.01));
  // Angular acceleration 2 mu g cos(theta) / r (clockwise: negative about z).
  CHECK(-m.alpha == Approx(2.0 * mu * std::cos(th)).epsilon(0.01));
}
