// Tangential spring history survives neighbour rebuilds: rebuilding every step changes nothing,
// and a frictional pile at rest under tilted gravity does not creep.
#include <algorithm>
#include <bit>
#include <cstdint>

#include <catch2/catch.hpp>

#include "testkit.hpp"

using namespace grainflow;

// A frictional bed of 250 polydisperse disks thrown about (velocity_spread), velocity Verlet.
const char* const frictional_bed = R"(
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

TEST_CASE("rebuilding the neighbour list every step gives the same state", "[history]") {
  const std::string det = GENERATE("verlet-list", "cells");
  const char* toml = frictional_bed;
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

TEST_CASE("a run keeps per slot and per grain only what it reads, with the same bits", "[history][memory]") {
  // What the memory plan (docs/bench/memory_3d.md) drops, each where nothing reads it: the slots
  // mode updates the springs in place (no history_new); U is summed in the force loop, in one block
  // or a tile per thread (no slot forces, no transpose); without frames no fn / ft2; velocity Verlet holds no Gear
  // derivatives. Every variant must give the gather's and the double buffer's bits.
  const char* toml = frictional_bed;
  const std::string no_frames = "output.vtk=false";
  auto one = testkit::simulation(testkit::config(toml, {no_frames}));
  // (grain 32: 250 grains at the default 256 would be one tile)
  auto two = testkit::simulation(
      testkit::config(toml, {no_frames, "parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.grain=32"}));
  auto twice = testkit::simulation(testkit::config(toml, {no_frames, "parallel.force_mode=\"pair-twice\""}));
  auto frames = testkit::simulation(testkit::config(toml));
  auto gear = testkit::simulation(testkit::config(toml, {no_frames, "simulation.integrator=\"gear\""}));
  // Every grain a wall candidate (rows for all), against the candidates' rows only.
  auto all_walls = testkit::simulation(testkit::config(toml, {no_frames, "neighbours.wall_list=false"}));
  for (int s = 0; s < 2000; ++s)
    for (auto* sim : {one.get(), two.get(), twice.get(), frames.get(), all_walls.get()}) sim->step();
  gear->step();
  REQUIRE(one->rebuilds() > 5);
  CHECK(one->observe().contacts > 100);
  const auto& l1 = one->pairs();
  CHECK(l1.history_new.empty());
  CHECK(l1.force.empty());
  CHECK(l1.in_slot.empty());
  CHECK(l1.fn.empty());
  // Two threads: a tile each, the same sums (SimulationT::tile_forces), no slot forces either;
  // frames read the slot forces, so they keep them, but not the gather's transpose.
  CHECK(two->tile_count() == 2);
  CHECK(two->pairs().force.empty());
  CHECK(two->pairs().in_slot.empty());
  CHECK(frames->pairs().force.size() == frames->pairs().slots());
  CHECK(frames->pairs().in_slot.empty());
  CHECK(frames->pairs().tau_hi.empty());
  CHECK(twice->pairs().history_new.size() == twice->pairs().history_old.size());
  CHECK(frames->pairs().fn.size() == frames->pairs().slots());
  CHECK(one->particles().d3.empty());
  CHECK(one->particles().q5.empty());
  CHECK(gear->particles().d3.size() == gear->particles().size());
  CHECK(two->state_hash() == one->state_hash());
  CHECK(twice->state_hash() == one->state_hash());
  CHECK(frames->state_hash() == one->state_hash());
  CHECK(all_walls->state_hash() == one->state_hash());
  CHECK(one->observe().wall_contacts > 10);
  const std::vector<double> springs = one->wall_history();
  CHECK(std::any_of(springs.begin(), springs.end(), [](double x) { return x != 0.0; }));
  CHECK(all_walls->wall_history() == springs);
  CHECK(two->wall_history() == springs);
}

TEST_CASE("frames read the slot forces of the step before them, whatever sums U", "[history][frames]") {
  // With frames (output.vtk) U is summed in the force loop as without (direct sums, one block or
  // a tile per thread), and the slot forces a frame reads are written on the unfused steps only,
  // the ones a frame follows. Each touching slot must hold the force that the paper's pair-twice
  // mode books for its lower id (the kernel's other path to the same slot), bit for bit, after
  // fused steps as after unfused ones, with and without tiles; and the states stay equal.
  const char* toml = frictional_bed;
  auto one = testkit::simulation(testkit::config(toml));
  auto two = testkit::simulation(
      testkit::config(toml, {"parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.grain=32"}));
  auto twice = testkit::simulation(testkit::config(toml, {"parallel.force_mode=\"pair-twice\""}));
  REQUIRE(one->direct_sums());
  REQUIRE(two->tile_count() == 2);
  for (int round = 0; round < 4; ++round) {
    for (int s = 0; s < 499; ++s)
      for (auto* sim : {one.get(), two.get(), twice.get()}) sim->step(true);
    for (auto* sim : {one.get(), two.get(), twice.get()}) sim->step();  // (a frame would follow)
    REQUIRE(one->state_hash() == twice->state_hash());
    REQUIRE(two->state_hash() == twice->state_hash());
    const auto& lt = twice->pairs();
    std::size_t touching = 0, differ_one = 0, differ_two = 0;
    for (std::size_t k = 0; k < lt.slots(); ++k) {
      if (!lt.active[k]) continue;
      ++touching;
      for (int c = 0; c < 2; ++c) {
        differ_one +=
            std::bit_cast<std::uint64_t>(one->pairs().force[k][c]) != std::bit_cast<std::uint64_t>(lt.force[k][c]);
        differ_two +=
            std::bit_cast<std::uint64_t>(two->pairs().force[k][c]) != std::bit_cast<std::uint64_t>(lt.force[k][c]);
      }
    }
    CAPTURE(round, touching);
    CHECK(touching > (round < 2 ? 10u : 100u));  // (the bed falls in first)
    CHECK(differ_one == 0);
    CHECK(differ_two == 0);
  }
}
