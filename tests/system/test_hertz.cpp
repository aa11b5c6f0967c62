// Hertz-Mindlin in a run, against formulas (issue 16), on every backend:
// - two disks colliding head-on at relative speed v = 0.1, 1, 10: the elastic (e = 1) contact
//   lasts 2.868 (m*^2 / (R* E*^2 v))^(1/5) (Johnson, Contact Mechanics, 11.4) within 1 %, and
//   they rebound with the requested e = 0.5 and 0.9 within 1 % at every speed;
// - a disk resting on the floor settles at the Hertz overlap (m g / K)^(2/3), K = (4/3) E* sqrt(r).
#include <catch2/catch.hpp>

#include <cmath>

#include "testkit.hpp"

using namespace grainflow;

namespace {

const double E = 1e4, nu = 0.3, es = E / (2.0 * (1.0 - nu * nu));

std::unique_ptr<Simulation> collision(double e, double v, const std::string& backend) {
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("material.restitution=" + std::to_string(e));
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
dt_fraction = 0.002
[particles]
count = 2
[box]
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
[material]
law = "hertz"
youngs_modulus = 10000.0
poisson = 0.3
impact_speed = 10.0
friction = 0.5
)",
                                   ov);
  Particles<2> p;  // radius 1, mass 1 (density 1/pi): m* = 0.5, R* = 0.5
  p.add(Vec<2>(0.0, 0.0), Vec<2>(0.5 * v, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  p.add(Vec<2>(2.0 + 1e-3, 0.0), Vec<2>(-0.5 * v, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  return testkit::simulation(c, std::move(p));
}

}  // namespace

TEST_CASE("Hertz: contact time and restitution of a head-on collision at three speeds", "[physics][hertz]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  for (double v : {0.1, 1.0, 10.0}) {
    const double t_hertz = 2.868 * std::pow(0.25 / (0.5 * es * es * v), 0.2);
    for (double e : {1.0, 0.9, 0.5}) {
      auto sim = collision(e, v, backend);
      const double dt = sim->derived().dt;
      long touching = 0;
      bool touched = false;
      for (long s = 0; s < 200000; ++s) {
        sim->step();
        const bool now = sim->count_contacts() > 0;
        touching += now;
        touched |= now;
        if (touched && !now) break;
      }
      const auto& p = sim->particles();
      const double rebound = (p.v[1].x() - p.v[0].x()) / v;
      INFO(backend << ": v = " << v << ", e = " << e << ": contact " << touching * dt << " (Hertz " << t_hertz
                   << "), rebound " << rebound);
      CHECK(rebound == Approx(e).epsilon(0.01));
      if (e == 1.0) CHECK(touching * dt == Approx(t_hertz).epsilon(0.01));
    }
  }
}

TEST_CASE("Hertz: a resting disk's overlap (m g / K)^(2/3)", "[physics][hertz]") {
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 10.0
height = 10.0
[material]
law = "hertz"
youngs_modulus = 10000.0
poisson = 0.3
restitution = 0.3
impact_speed = 1.0
)");
  Particles<2> p;
  p.add(Vec<2>(5.0, 1.0), Vec<2>::Zero(), 0.0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, static_cast<long>(std::ceil(60.0 / sim->derived().dt)));
  const double m = sim->particles().mass[0], k = 4.0 / 3.0 * es * std::sqrt(1.0);
  const double delta = 1.0 - sim->particles().x[0].y();
  CHECK(delta == Approx(std::pow(m * 1.0 / k, 2.0 / 3.0)).epsilon(1e-6));
}
