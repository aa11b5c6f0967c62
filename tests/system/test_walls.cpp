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

double final_speed(const std::vector<std::string>& overrides, double y0 = 0.5) {
  const Config c = testkit::config(base, overrides);
  Particles<2> p;
  p.add(Vec<2>(5.0, y0), Vec<2>(1.0, 0.0), 0.0, 0.5, c.particles.density, ParticleType::grain);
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

// The lever arm of a wall contact (material.lever_arm): the same rolling end state with the arm
// a = r - delta (the contact point, the default) or a = r (the radius, LAMMPS's fix wall/gran:
// 2/3 v0 for a disk). A soft floor (k_n = 50: delta = m g / k_n = r / 100) sets them 0.7 % apart.
// The disk starts at its resting overlap: a bounce would make the normal force differ from m g
// while it slides, and the angular momentum about the floor line would not be kept.
TEST_CASE("a wall contact's lever arm: the contact point, or the radius", "[physics][walls]") {
  const double r = 0.5, m = r * r, delta = m * 1.0 / 50.0, a = r - delta;
  CHECK(final_speed({"walls.bottom.kn=50.0"}, a) == Approx(1.0 / (1.0 + 0.5 * r * r / (a * a))).epsilon(1e-4));
  // The start line says when the radius is used, and only then.
  CHECK(testkit::simulation(testkit::config(base, {"material.lever_arm=\"radius\""}))
            ->describe()
            .find("lever_arm=radius") != std::string::npos);
  CHECK(testkit::simulation(testkit::config(base))->describe().find("lever_arm") == std::string::npos);
  CHECK(final_speed({"walls.bottom.kn=50.0", "material.lever_arm=\"radius\""}, a) == Approx(2.0 / 3.0).epsilon(1e-4));
}

// The velocity a moving wall has in the forces at t + dt (engine/sim/walls.cpp): at the grains'
// velocity's time, t + dt/2 for velocity Verlet and t + dt for Gear, or with
// shaking.wall_velocity = "end_of_step" at t + dt for both (LAMMPS's fix wall/gran wiggle);
// the position is at t + dt in every case. Against the box's analytic motion, exactly.
TEST_CASE("a shaken wall's velocity in the forces: at the grains' time, or at the step's end", "[physics][walls]") {
  const std::string integrator = GENERATE("verlet", "gear");
  const std::string when = GENERATE("grains", "end_of_step");
  const Config c = testkit::config(base, {"simulation.integrator=\"" + integrator + "\"", "shaking.gamma=0.5",
                                          "shaking.period=10.0", "shaking.wall_velocity=\"" + when + "\""});
  Particles<2> p;
  p.add(Vec<2>(5.0, 0.5), Vec<2>(0.0, 0.0), 0.0, 0.5, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, 7);
  const double dt = sim->derived().dt, t_next = static_cast<double>(7) * dt;
  const bool half = integrator == "verlet" && when == "grains";
  const Wall<2> at_end = sim->box().wall(wall_bottom, t_next),
                at_half = sim->box().wall(wall_bottom, t_next - 0.5 * dt);
  CAPTURE(integrator, when, sim->wall(wall_bottom).velocity[1], at_end.velocity[1], at_half.velocity[1]);
  REQUIRE(at_end.velocity[1] != at_half.velocity[1]);
  CHECK(sim->wall(wall_bottom).point[1] == at_end.point[1]);
  CHECK(sim->wall(wall_bottom).velocity[1] == (half ? at_half : at_end).velocity[1]);
}
