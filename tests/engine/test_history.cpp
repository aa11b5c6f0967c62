// Tangential spring history survives neighbour rebuilds: rebuilding every step changes nothing,
// and a frictional pile at rest under tilted gravity does not creep.
#include <catch2/catch.hpp>

#include "testkit.hpp"

using namespace grainflow;

TEST_CASE("rebuilding the neighbour list every step gives the same state", "[history]") {
  const std::string det = GENERATE("verlet-list", "cells");
  const char* toml = R"(
[particles]
count = 250
polydispersity = 0.3
layout = "random"
velocity_spread = 0.5
seed = 9
[box]
width = 25.0
[material]
friction = 0.5
[simulation]
integrator = "verlet"
)";
  auto a = testkit::simulation(testkit::config(toml, {"simulation.detector=\"" + det + "\""}));
  auto b =
      testkit::simulation(testkit::config(toml, {"simulation.detector=\"" + det + "\"", "neighbours.rebuild_every=1"}));
  std::size_t sliding = 0;
  for (int s = 0; s < 3000; ++s) {
    a->step();
    b->step();
    sliding = std::max(sliding, a->observe().sliding);
  }
  CHECK(b->rebuilds() >= 3000);
  CHECK(a->rebuilds() < b->rebuilds() / 3);
  CHECK(sliding > 10);  // friction is doing something
  CHECK(a->state_hash() == b->state_hash());
}

TEST_CASE("a frictional pile resting under tilted gravity does not creep across rebuilds", "[history]") {
  // Disks in the corner of the floor and the left wall, gravity tilted 25 degrees towards the
  // wall: below the slip angle the springs hold the pile. Losing the spring at a rebuild would
  // let it slip a little each time.
  const double th = 25.0 * M_PI / 180.0;
  const std::string g = "gravity.vector=[" + std::to_string(-std::sin(th)) + "," + std::to_string(-std::cos(th)) + "]";
  auto sim = testkit::simulation(testkit::config(R"(
[particles]
count = 60
polydispersity = 0.05
seed = 4
[box]
width = 12.0
right = false
[material]
friction = 0.8
[simulation]
integrator = "verlet"
[neighbours]
rebuild_every = 1
)",
                                                 {g}));
  testkit::run(*sim, 30000);  // settle
  const auto x0 = sim->particles().x;
  const long before = sim->rebuilds();
  testkit::run(*sim, 10000);
  double drift = 0;
  for (std::size_t i = 0; i < x0.size(); ++i) drift = std::max(drift, (sim->particles().x[i] - x0[i]).norm());
  CHECK(sim->rebuilds() - before == 10000);
  CHECK(sim->count_contacts() > 50);
  CAPTURE(drift);
  CHECK(drift < 1e-6);
}
