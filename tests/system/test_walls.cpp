// Per-wall parameters (issue 16): [walls.bottom] etc. override [walls] for one wall. A disk
// sliding on a frictional floor (the other walls and [walls] frictionless) ends up rolling at
// v0 / (1 + I / (m a^2)), a = the contact arm r - delta (the classic 2/3 v0 for a = r; impulse
// balance about the contact point, e.g. Routh, Dynamics of a System of Rigid Bodies); with a
// frictionless floor it keeps v0. The effective configuration writes the section back.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/io/config.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {
const char* base = R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 100.0
height = 10.0
[walls]
friction = 0.0
[walls.bottom]
friction = 0.5
tangential_damping = 2.0
)";

double final_speed(const std::vector<std::string>& overrides) {
  const Config c = testkit::config(base, overrides);
  Particles<2> p;
  p.add(Vec<2>(5.0, 0.5), Vec<2>(1.0, 0.0), 0.0, 0.5, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, 20000);
  return sim->particles().v[0].x();
}
}  // namespace

TEST_CASE("per-wall parameters: a frictional floor under frictionless walls", "[physics][walls]") {
  const Config c = testkit::config(base);
  REQUIRE(c.material.walls[wall_bottom].has_value());
  CHECK(c.material.wall_params(wall_bottom).mu == 0.5);
  CHECK(c.material.wall_params(wall_left).mu == 0.0);
  // Rolling at the end: m g / k_n sinks the centre by delta = m g / k_n (m = r^2 with rho = 1/pi).
  const double r = 0.5, m = r * r, delta = m * 1.0 / 1000.0, a = r - delta;
  CHECK(final_speed({}) == Approx(1.0 / (1.0 + 0.5 * r * r / (a * a))).epsilon(1e-4));
  CHECK(final_speed({"walls.bottom.friction=0.0"}) == Approx(1.0).epsilon(1e-9));  // --set reaches the section
  // The effective configuration keeps the section, and reads back the same.
  const std::string toml = config_to_toml(c);
  CHECK(toml.find("[walls.bottom]") != std::string::npos);
  const Config again = parse_config(toml, "again.toml");
  CHECK(again.material.wall_params(wall_bottom).mu == 0.5);
  CHECK(again.material.wall_params(wall_bottom).gamma_t == 2.0);
  CHECK_FALSE(again.material.walls[wall_top].has_value());
}
