// Conservation laws: momentum of a wall-less, gravity-free cluster to rounding; energy of an
// undamped frictionless gas in a closed elastic box to a stated bound.
#include <catch2/catch.hpp>

#include "testkit.hpp"

using namespace grainflow;

namespace {

Vec<2> momentum(const Particles<2>& p) {
  Vec<2> m = Vec<2>::Zero();
  for (std::size_t i = 0; i < p.size(); ++i) m += p.mass[i] * p.v[i];
  return m;
}

double energy(const Particles<2>& p) {
  double e = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    e += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 * p.inertia[i] * p.w[i] * p.w[i];
  return e;
}

}  // namespace

TEST_CASE("momentum of a free cluster is conserved to rounding", "[physics][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  // A dense, polydisperse, frictional, damped cluster with random velocities and an intruder.
  const Config c = testkit::config(R"(
[particles]
count = 400
polydispersity = 0.2
layout = "random"
gap = 0.0
velocity_spread = 1.0
intruder_factor = 3.0
seed = 7
[box]
width = 40.0
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
[material]
friction = 0.5
damping = 0.3
)",
                                   ov);
  auto sim = testkit::simulation(c);
  const Vec<2> p0 = momentum(sim->particles());
  double scale = 0;
  for (std::size_t i = 0; i < sim->particles().size(); ++i)
    scale += sim->particles().mass[i] * sim->particles().v[i].norm();
  testkit::run(*sim, 2000);
  REQUIRE(sim->count_contacts() > 0);
  const Vec<2> p1 = momentum(sim->particles());
  CAPTURE(backend, integrator, p0.x(), p1.x(), p0.y(), p1.y(), scale);
  CHECK((p1 - p0).norm() < 1e-12 * scale);
}

TEST_CASE("an undamped frictionless gas conserves energy", "[physics][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  const Config c = testkit::config(R"(
[particles]
count = 300
polydispersity = 0.1
gap = 0.5
velocity_spread = 1.0
seed = 3
[box]
width = 60.0
height = 60.0
top = true
[gravity]
vector = [0.0, 0.0]
[material]
damping = 0.0
friction = 0.0
)",
                                   ov);
  auto sim = testkit::simulation(c);
  const double e0 = energy(sim->particles());
  // 20 time units: every grain collides many times (5 in the short form CI runs under ASan).
  const double span = std::getenv("GRAINFLOW_SHORT") ? 5.0 : 20.0;
  const long steps = static_cast<long>(span / sim->derived().dt);
  testkit::run(*sim, steps);
  const double e1 = energy(sim->particles()) + sim->observe().elastic;
  // Bounds over 20 time units at each integrator's default step: Gear (t_c/200) 2e-4; velocity
  // Verlet at the paper's t_c/10 5e-3 (measured 2.5e-3: the force switching on and off between
  // steps costs O(dt) per collision).
  const double bound = integrator == "gear" ? 2e-4 : 5e-3;
  CAPTURE(backend, integrator, e0, e1, steps);
  CHECK(std::abs(e1 - e0) < bound * e0);
}
