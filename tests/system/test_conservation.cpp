// Conservation laws: momentum of a wall-less, gravity-free cluster to rounding; energy of an
// undamped frictionless gas in a closed elastic box to a stated bound.
#include <catch2/catch.hpp>

#include <cmath>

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

// Total angular momentum about the origin, orbital plus spin: sum m (x cross v) + I w.
double angular_momentum(const Particles<2>& p, double* scale) {
  double l = 0;
  *scale = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double orbital = p.mass[i] * (p.x[i].x() * p.v[i].y() - p.x[i].y() * p.v[i].x());
    l += orbital + p.inertia[i] * p.w[i];
    *scale += p.mass[i] * p.x[i].norm() * p.v[i].norm() + p.inertia[i] * std::abs(p.w[i]);
  }
  return l;
}

// A dense, polydisperse, frictional, damped cluster of 400 grains and an intruder, with random
// velocities of the given spread, in a box without walls or gravity: nothing acts from outside.
Config free_cluster(double velocity_spread, const std::vector<std::string>& overrides) {
  auto ov = overrides;
  ov.push_back("particles.velocity_spread=" + std::to_string(velocity_spread));
  return testkit::config(R"(
[particles]
count = 400
polydispersity = 0.2
layout = "random"
gap = 0.0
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
}

}  // namespace

// Angular momentum with friction (issue 16): the contact forces act at one point shared by both
// grains (the middle of the overlap, lever arms r - delta/2 summing to the centre distance), so
// torques and forces of a pair cancel about any point, and velocity Verlet, whose drift is along
// v and whose kicks are along the forces, keeps sum m x cross v + I w to rounding (Hairer,
// Lubich & Wanner, Geometric Numerical Integration, ch. IV). With the full radii as lever arms
// a contact left a torque delta F_t: the cluster below drifted by 2e-4..6e-4 in 5000 steps.
TEST_CASE("angular momentum of a free frictional spinning cluster is conserved (Verlet)", "[physics][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("simulation.integrator=\"verlet\"");
  const Config c = free_cluster(0.2, ov);
  auto sim = testkit::simulation(c);
  auto& pm = sim->particles_mut();
  for (std::size_t i = 0; i < pm.size(); ++i) pm.w[i] = 0.5 * std::sin(1.7 * static_cast<double>(i));  // spins
  double scale0 = 0, scale1 = 0;
  const double l0 = angular_momentum(sim->particles(), &scale0);
  std::size_t contacts = 0;
  for (int k = 0; k < 50; ++k) {
    testkit::run(*sim, 40);
    contacts += sim->count_contacts();
  }
  REQUIRE(contacts > 100);  // frictional contacts all along (the sparse cluster spreads slowly)
  const double l1 = angular_momentum(sim->particles(), &scale1);
  INFO("L0 = " << l0 << ", L1 = " << l1 << ", scale " << scale0 << ", relative change " << (l1 - l0) / scale0);
  CHECK(std::abs(l1 - l0) < 1e-12 * scale0);
}

// With the full radii as lever arms (material.lever_arm = "radius", LAMMPS's gran/* convention)
// the pair's torques no longer cancel: about any point the pair adds (|d| - r_i - r_j) n x F_t
// = -delta n x F_t per contact (d the centre distance, F_t the tangential force on i). Velocity
// Verlet's kicks then change sum m x cross v + I w by dt/2 (T_n + T_n+1) per step, T the sum of
// those torques at the step's two force evaluations (its drift keeps x cross v); the change
// over the run is that sum to rounding, and far from zero.
TEST_CASE("with the radius lever arms each contact adds -delta n x F_t to the angular momentum",
          "[physics][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("simulation.integrator=\"verlet\"");
  ov.push_back("material.lever_arm=\"radius\"");
  ov.push_back("simulation.energy_budget=true");  // the per-slot overlap, normal and F_t
  const Config c = free_cluster(0.2, ov);
  auto sim = testkit::simulation(c);
  auto& pm = sim->particles_mut();
  for (std::size_t i = 0; i < pm.size(); ++i) pm.w[i] = 0.5 * std::sin(1.7 * static_cast<double>(i));
  auto net_torque = [&] {
    const auto& l = sim->pairs();
    double t = 0;
    for (std::size_t k = 0; k < l.slots(); ++k) {
      if (!l.active[k]) continue;
      const auto& n = l.bud_n[k];
      const auto& ft = l.bud_ft[k];
      t += -l.bud_delta[k] * (n.x() * ft.y() - n.y() * ft.x());
    }
    return t;
  };
  const double dt = sim->derived().dt;
  testkit::run(*sim, 1);
  double scale = 0;
  const double l0 = angular_momentum(sim->particles(), &scale);
  double t_prev = net_torque(), predicted = 0, magnitude = 0;
  for (int s = 0; s < 2000; ++s) {
    testkit::run(*sim, 1);
    const double t = net_torque();
    predicted += 0.5 * dt * (t_prev + t);
    magnitude += 0.5 * dt * (std::abs(t_prev) + std::abs(t));
    t_prev = t;
  }
  const double l1 = angular_momentum(sim->particles(), &scale);
  CAPTURE(backend, l0, l1, l1 - l0, predicted, (l1 - l0) - predicted, magnitude, scale);
  REQUIRE(std::abs(predicted) > 1e-9 * scale);  // the radii's torque: a thousand times the tolerance
  CHECK(std::abs((l1 - l0) - predicted) < 1e-12 * scale + 1e-9 * magnitude);
}

TEST_CASE("momentum of a free cluster is conserved to rounding", "[physics][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  // A dense, polydisperse, frictional, damped cluster with random velocities and an intruder.
  const Config c = free_cluster(1.0, ov);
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
