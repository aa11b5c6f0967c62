// The richer VTK frame (issue 14) against statics: a disk resting on the floor under gravity.
// Its wall contact carries the weight, F = m g (Newton), at the contact point on the floor,
// and its Love-Weber stress sigma = (1/V) sum_c r_c (x) f_c (Love 1927; Weber 1966; e.g.
// Andreotti, Forterre & Pouliquen, Granular Media (2013), eq. 2.41) is sigma_yy = -(r - delta)
// m g / (pi r^2), every other component 0 (tension positive).
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/io/frame_output.hpp"
#include "testkit.hpp"

using namespace grainflow;

TEST_CASE("frame: a resting disk's wall force and stress tensor", "[io][unit]") {
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 10.0
height = 10.0
[material]
kn = 1000.0
)");
  Particles<2> p;
  p.add(Vec<2>(5.0, 0.6), Vec<2>::Zero(), 0.0, 0.5, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, static_cast<long>(std::ceil(40.0 / sim->derived().dt)));
  const io::Frame f = io::make_frame(*sim);
  const double m = sim->particles().mass[0], r = 0.5, y = sim->particles().x[0].y();
  REQUIRE(f.wall_contacts.point.size() == 1);
  CHECK(f.wall_contacts.wall[0] == wall_bottom);
  CHECK(f.wall_contacts.force[0][1] == Approx(m * 1.0).epsilon(1e-9));
  CHECK(std::abs(f.wall_contacts.force[0][0]) < 1e-9);
  CHECK(f.wall_contacts.point[0][1] == Approx(0.0).margin(1e-12));
  CHECK(f.wall_contacts.overlap[0] == Approx(r - y).epsilon(1e-9));
  REQUIRE(f.grains.stress.size() == 1);
  const auto& s = f.grains.stress[0];
  CHECK(s[4] == Approx(-y * m * 1.0 / (M_PI * r * r)).epsilon(1e-9));  // yy; the arm is the centre's height
  for (int k : {0, 1, 2, 3, 5, 6, 7, 8}) CHECK(std::abs(s[static_cast<std::size_t>(k)]) < 1e-9);
  CHECK(f.grains.coordination[0] == 1);
}

// Wall forces are an output (issue 16): a settled column of disks in a narrow box puts its
// weight on the floor, which receives -M g (statics), and the side walls receive no net vertical
// force from frictionless contacts.
TEST_CASE("walls: the floor under a settled column receives minus its weight", "[io][unit]") {
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 1.05
height = 20.0
[walls]
friction = 0.0
)");
  Particles<2> p;
  double weight = 0;
  for (int k = 0; k < 6; ++k) {
    p.add(Vec<2>(0.525, 0.55 + 1.1 * k), Vec<2>::Zero(), 0.0, 0.5, c.particles.density, ParticleType::grain);
    weight += p.mass.back() * 1.0;
  }
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, static_cast<long>(std::ceil(80.0 / sim->derived().dt)));
  const Observables o = sim->observe();
  CHECK(o.wall_force[wall_bottom][1] == Approx(-weight).epsilon(1e-3));
  CHECK(std::abs(o.wall_force[wall_bottom][0]) < 1e-6 * weight);
  CHECK(std::abs(o.wall_force[wall_left][1]) < 1e-6 * weight);
  CHECK(std::abs(o.wall_force[wall_right][1]) < 1e-6 * weight);
  // A centred column: no torque about the floor's midpoint.
  CHECK(std::abs(o.wall_torque[wall_bottom][2]) < 1e-6 * weight);
}

// Trace row 0 counts the contacts of the start state (issue 14): a disk placed resting on the
// floor is a wall contact before any step; and frictionless contacts never count as sliding.
TEST_CASE("observables: wall contacts at the start, no sliding without friction", "[io][unit]") {
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
[particles]
count = 1
[box]
width = 10.0
height = 10.0
[material]
friction = 0.0
[walls]
friction = 0.0
[gravity]
vector = [0.0, 0.0]
)");
  Particles<2> p;
  p.add(Vec<2>(2.0, 0.49), Vec<2>(0.3, 0.0), 0.0, 0.5, c.particles.density, ParticleType::grain);
  p.add(Vec<2>(5.0, 5.0), Vec<2>(0.1, 0.2), 0.0, 0.5, c.particles.density, ParticleType::grain);  // sliding past
  p.add(Vec<2>(5.0, 5.98), Vec<2>(0.0, -0.2), 0.0, 0.5, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  const Observables o0 = sim->observe();
  CHECK(o0.wall_contacts == 1);  // the first disk touches the floor at step 0
  CHECK(o0.contacts == 1);       // the other two touch each other
  std::size_t contacts = 0;
  for (int s = 0; s < 20; ++s) {
    sim->step();
    const Observables o = sim->observe();
    CHECK(o.sliding == 0);  // frictionless: a tangential motion is not sliding
    contacts += o.contacts;
  }
  CHECK(contacts > 0);
}
