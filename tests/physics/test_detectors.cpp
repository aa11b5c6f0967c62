// The three contact searches give the same candidates and the same contacts as a brute-force
// reference, with polydisperse grains and large intruders, on every backend.
#include <catch2/catch.hpp>

#include <random>
#include <set>

#include "algorithms/detection/detection.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

using PairSet = std::set<std::pair<std::uint32_t, std::uint32_t>>;

template <int D>
PairSet as_set(const PairListT<D>& l, bool active_only) {
  PairSet s;
  for (std::size_t i = 0; i + 1 < l.row.size(); ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k)
      if (!active_only || l.active[k]) s.emplace(static_cast<std::uint32_t>(i), l.partner[k]);
  return s;
}

template <int D>
PairSet brute_force(const Particles<D>& p, double skin) {
  PairSet s;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j)
      if ((p.x[i] - p.x[j]).norm() < p.radius[i] + p.radius[j] + skin) s.emplace(i, j);
  return s;
}

template <int D>
Particles<D> random_cloud(std::size_t n, double box, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Particles<D> p;
  auto at = [&](double f0, double f1, double f2) {
    Vec<D> x;
    x[0] = f0 * box;
    x[1] = f1 * box;
    if constexpr (D == 3) x[2] = f2 * box;
    return x;
  };
  for (std::size_t i = 0; i < n; ++i)
    p.add(at(u(rng), u(rng), u(rng)), Vec<D>::Zero(), SpinTraits<D>::zero(), 0.5 + 0.5 * u(rng), 1.0,
          ParticleType::grain);
  // Two intruders, 3x and 5x the largest radius.
  p.add(at(0.5, 0.5, 0.5), Vec<D>::Zero(), SpinTraits<D>::zero(), 3.0, 1.0, ParticleType::intruder);
  p.add(at(0.1, 0.9, 0.3), Vec<D>::Zero(), SpinTraits<D>::zero(), 5.0, 1.0, ParticleType::intruder);
  return p;
}

// The searches against the brute-force set, and the cell lists equal to all-pairs' arrays.
template <int D>
void check_searches(std::size_t n, double box) {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  ParallelConfig pc;
  pc.backend = backend == "serial" ? BackendKind::serial : backend == "tbb" ? BackendKind::tbb : BackendKind::openmp;
  pc.threads = 2;
  auto exec = make_executor(pc.executor());
  const Particles<D> p = random_cloud<D>(n, box, 11);
  for (double skin : {0.0, 0.1, 0.5}) {
    const PairSet ref = brute_force(p, skin);
    PairListT<D> a, c1, c2;
    exec->execute([&] {
      build_all_pairs(p, skin, *exec, 64, a);
      CellGrid<D> grid(p);
      REQUIRE(grid.large().size() == 2);
      grid.build_pairs(p, skin, CellInsertion::counting, *exec, 64, c1);
      grid.build_pairs(p, skin, CellInsertion::concurrent, *exec, 64, c2);
    });
    CAPTURE(D, backend, skin, ref.size());
    CHECK(as_set(a, false) == ref);
    CHECK(as_set(c1, false) == ref);
    // Identical arrays, not just sets: rows are ascending and the order is deterministic.
    CHECK(c1.row == a.row);
    CHECK(c1.partner == a.partner);
    CHECK(c2.row == a.row);
    CHECK(c2.partner == a.partner);
  }
}

}  // namespace

TEST_CASE("all-pairs and cell searches give the brute-force candidate set", "[detect]") {
  check_searches<2>(1500, 40.0);
}

// 3D: a small grain's stencil is nine runs of three cells, an intruder's a wide box of them.
TEST_CASE("D = 3: all-pairs and cell searches give the brute-force candidate set", "[detect]") {
  check_searches<3>(3000, 14.0);
}

TEST_CASE("the three detectors give identical contacts and states on a packing with an intruder", "[detect]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const char* toml = R"(
[particles]
count = 300
polydispersity = 0.3
layout = "random"
gap = 0.02
intruder_factor = 3.0
velocity_spread = 0.5
seed = 5
[box]
width = 30.0
[simulation]
integrator = "verlet"
[shaking]
gamma = 2.0
period = 2.0
)";
  std::vector<std::unique_ptr<Simulation>> sims;
  for (const char* det : {"all-pairs", "verlet-list", "cells"}) {
    auto ov = testkit::backend_overrides(backend);
    ov.push_back(std::string("simulation.detector=\"") + det + "\"");
    sims.push_back(testkit::simulation(testkit::config(toml, ov)));
  }
  std::size_t max_contacts = 0;
  for (int s = 0; s < 1500; ++s) {
    for (auto& sim : sims) sim->step();
    const PairSet c0 = as_set(sims[0]->pairs(), true);
    max_contacts = std::max(max_contacts, c0.size());
    // The all-pairs list with no skin is exactly the set of overlapping pairs.
    REQUIRE(c0 == brute_force(sims[0]->particles(), 0.0));
    REQUIRE(as_set(sims[1]->pairs(), true) == c0);
    REQUIRE(as_set(sims[2]->pairs(), true) == c0);
  }
  CHECK(max_contacts > 200);
  CHECK(sims[1]->rebuilds() > 1);
  CHECK(sims[2]->rebuilds() > 1);
  CHECK(sims[0]->state_hash() == sims[1]->state_hash());
  CHECK(sims[0]->state_hash() == sims[2]->state_hash());
}
