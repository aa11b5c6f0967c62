// A run cut into spatial domains (issue 19, engine/sim/domains.hpp) gives the serial run's state
// bit for bit, for every number of domains, while grains migrate between them and cross-domain
// pairs are evaluated on both sides. The domains here are threads of one process; the MPI
// backend moves the same data between ranks.
#include <catch2/catch.hpp>

#include "engine/sim/domains.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

// The shaken sample cut down (tests/reliability/gftest.py small_bnut): 300 grains and the
// intruder in a box 30 wide, shaken from step 300, every output observer off.
const std::vector<std::string> small_shaken = {"particles.count=300",
                                               "box.width=30",
                                               "particles.velocity_spread=1.0",
                                               "shaking.start_steps=300",
                                               "shaking.period=0",
                                               "shaking.period_steps=1000",
                                               "simulation.energy_budget=false",
                                               "observe.convection_nx=0",
                                               "observe.convection_ny=0",
                                               "output.vtk=false"};

template <int D>
Config sample_config(const char* file, std::vector<std::string> extra) {
  std::vector<std::string> o = small_shaken;
  o.insert(o.end(), extra.begin(), extra.end());
  Config c = load_config(std::string(GRAINFLOW_SOURCE_DIR) + "/samples/" + file, o);
  c.observe.strobe_phase = -1;  // (no key unsets it)
  c.output.strobe_phase = -1;
  return c;
}

template <int D>
void check_domains(const Config& c, long steps, std::initializer_list<int> ranks, bool migrates = false) {
  Particles<D> p = make_particles_d<D>(c);
  validate_particles(p, c);
  SimulationT<D> serial(c, p);
  testkit::run(serial, steps);
  const std::uint64_t want = serial.state_hash();
  INFO("serial: " << serial.rebuilds() << " rebuilds, " << serial.count_contacts() << " contacts");
  for (int r : ranks) {
    DomainRun<D> run(c, p, r);
    run.run(steps);
    std::size_t owned = 0, ghosts = 0;
    long migrated = 0, cuts = run.stats(0).cuts, rebuilds = run.stats(0).rebuilds;
    for (int k = 0; k < r; ++k) {
      owned += run.stats(k).owned;
      ghosts += run.stats(k).ghosts;
      migrated += run.stats(k).migrated;
      CHECK(run.stats(k).cuts == cuts);  // collective: every domain cut at the same rebuilds
      CHECK(run.stats(k).imbalance <= 1.0 + c.parallel.rebalance + 1e-12);
    }
    INFO(r << " domains: " << rebuilds << " rebuilds, " << cuts << " cuts, " << migrated << " migrations, " << ghosts
           << " ghosts");
    CHECK(run.state_hash() == want);
    if (c.simulation.energy_budget)  // the budget's exact sums: the serial run's bits on every domain
      for (int k = 0; k < r; ++k) {
        const EnergyBudget& e = run.energy(k);
        const EnergyBudget& s = serial.dynamic_state().energy;
        CAPTURE(k, e.wall_work, s.wall_work, e.normal_damping, s.normal_damping, e.sliding, s.sliding);
        CHECK(e.wall_work == s.wall_work);
        CHECK(e.normal_damping == s.normal_damping);
        CHECK(e.tangential_damping == s.tangential_damping);
        CHECK(e.sliding == s.sliding);
        CHECK(e.rolling == s.rolling);
      }
    CHECK(owned == p.size());
    if (r > 1) CHECK(ghosts > 0);
    if (r > 1 && migrates) {
      CHECK(migrated > 20);  // grains did move between domains, with their state and histories
      CHECK(rebuilds > 20);
      CHECK(cuts > 1);  // the gas drifts out of balance: the domains were cut again
    }
  }
}

}  // namespace

TEST_CASE("a run cut into 1 to 4 domains ends in the serial run's state, 2D", "[domains]") {
  const std::string integrator = GENERATE("verlet", "gear");
  std::vector<std::string> extra = {"simulation.integrator=\"" + integrator + "\""};
  if (integrator == "gear") extra.push_back("simulation.dt_fraction=0.005");
  check_domains<2>(sample_config<2>("brazil_nut.toml", extra), 1500, {1, 2, 3, 4});
}

TEST_CASE("a run cut into domains ends in the serial run's state, 3D", "[domains]") {
  const Config c =
      sample_config<3>("brazil_nut_3d.toml", {"particles.count=600", "box.width=16", "box.depth=12",
                                              "particles.intruder_factor=2.5", "particles.velocity_spread=0.5"});
  check_domains<3>(c, 1200, {2, 3});
}

// A frictional granular gas in a closed box without gravity: fast grains cross the domains'
// cuts all the time, so grains migrate at every cut, and colliding pairs straddle the cuts.
// `particles` adds to (or overrides) its [particles] table, `box` is its width and height.
namespace {
Config granular_gas(const std::string& particles, const std::string& box) {
  return testkit::config(R"(
[simulation]
integrator = "verlet"
detector = "cells"
energy_budget = false
[particles]
count = 300
polydispersity = 0.2
layout = "random"
velocity_spread = 3.0
)" + particles + R"(
[box]
)" + box + R"(
top = true
[material]
friction = 0.5
damping = 0.3
[gravity]
vector = [0.0, 0.0]
[parallel]
rebalance = 0.02
[output]
vtk = false
)");
}
}  // namespace

TEST_CASE("a granular gas whose grains migrate between domains ends in the serial run's state", "[domains]") {
  check_domains<2>(granular_gas("seed = 11", "width = 60.0\nheight = 40.0"), 3000, {2, 3, 4}, true);
}

// The same gas around a large grain (radius 5 against 1 +- 20 %): every domain holds it, and a
// small grain is a ghost of the large grain's owner when it is near the large grain rather than
// near the owner's region (the halo is set by the small grains: docs/scale-out.md). The gas
// pushes the large grain about and the cuts move, so its pairs straddle the cuts; a pair missed
// by the narrow halo would change the state (it does with the targeted halo switched off).
TEST_CASE("a large grain among migrating small ones keeps the halo small and the serial state", "[domains]") {
  check_domains<2>(granular_gas("intruder_factor = 5.0\nseed = 5", "width = 60.0\nheight = 44.0"), 3000, {2, 3, 4},
                   true);
}

// The energy budget is summed exactly (fixed point, engine/sim/observers.cpp): each domain adds
// its own grains' terms and the domains' sums are added exactly, so every domain's totals are the
// serial run's, bit for bit, whatever the cut and the migrations (the shaken sample cut down, its
// gas phase included, a frictional gas whose grains migrate all the time, the 3D sample cut down).
TEST_CASE("the energy budget of a decomposed run is the serial run's, bit for bit", "[domains]") {
  check_domains<2>(sample_config<2>("brazil_nut.toml", {"simulation.energy_budget=true"}), 1500, {2, 3});
  Config gas = granular_gas("seed = 11", "width = 60.0\nheight = 40.0");
  gas.simulation.energy_budget = true;
  check_domains<2>(gas, 3000, {2, 3, 4}, true);
  check_domains<3>(
      sample_config<3>("brazil_nut_3d.toml",
                       {"particles.count=600", "box.width=16", "box.depth=12", "particles.intruder_factor=2.5",
                        "particles.velocity_spread=0.5", "simulation.energy_budget=true"}),
      600, {2, 3});
}

// A grain that crosses two cuts at once: a lattice of 400 grains at rest (no gravity) is cut into
// 2 x 2 domains meeting at the box's centre (20, 20), and the grain at (19, 19) moves
// diagonally through that corner, from the lower-left domain straight into the upper-right one,
// which shares no face with it, between two rebuilds. It migrates with its whole state; the
// end state and the energy budget are the serial run's.
TEST_CASE("a grain crossing two cuts in one rebuild interval migrates with the serial state", "[domains]") {
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
detector = "cells"
energy_budget = true
[particles]
count = 400
[box]
width = 40.0
height = 40.0
top = true
[gravity]
vector = [0.0, 0.0]
[output]
vtk = false
)");
  Particles<2> p;
  for (int a = 0; a < 20; ++a)
    for (int b = 0; b < 20; ++b) {
      const bool mover = a == 9 && b == 9;
      p.add(Vec<2>(1.0 + 2.0 * a, 1.0 + 2.0 * b), mover ? Vec<2>(0.5, 0.5) : Vec<2>(0.0, 0.0), 0.0, 0.5,
            c.particles.density, ParticleType::grain);
    }
  SimulationT<2> serial(c, p);
  const long steps = 1200;  // the corner at about step 570, the grain at (21, 21) hit after it
  testkit::run(serial, steps);
  DomainRun<2> run(c, p, 4);
  run.run(steps);
  long far = 0, cuts = 0;
  for (int k = 0; k < 4; ++k) {
    far += run.stats(k).migrated_far;
    cuts = std::max(cuts, run.stats(k).cuts);
  }
  INFO(far << " migrations across two cuts, " << cuts << " cuts");
  CHECK(far >= 1);
  CHECK(cuts == 1);  // the regions stayed
  CHECK(run.state_hash() == serial.state_hash());
  CHECK(run.energy(0).normal_damping == serial.dynamic_state().energy.normal_damping);
}

TEST_CASE("domains with TBB threads inside each domain", "[domains]") {
  check_domains<2>(sample_config<2>("brazil_nut.toml", {"parallel.backend=\"tbb\"", "parallel.threads=2"}), 1000, {2});
}

TEST_CASE("a decomposed run refuses what it does not support yet, naming the key", "[domains]") {
  const Config c = sample_config<2>("brazil_nut.toml", {});
  Particles<2> p = make_particles_d<2>(c);
  const Config one = sample_config<2>("brazil_nut.toml", {});
  CHECK_THROWS_WITH(DomainRun<2>(one, p, 400), Catch::Contains("at least one grain"));
}
