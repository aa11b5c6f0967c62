// Bit-identical results: the Brazil-nut sample gives one state hash on the serial, TBB and
// OpenMP backends at 1, 2 and 4 threads, with both force modes, every partitioner/schedule and
// both cell insertions; and 100 repeated 2-thread runs of a dense system give one hash.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>
#include <tuple>

#include "engine/io/text_output.hpp"
#include "engine/sim/kernels.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

std::uint64_t run_sample(const std::vector<std::string>& extra, long steps) {
  std::vector<std::string> ov = {"shaking.start_steps=1000", "output.vtk=false"};
  ov.insert(ov.end(), extra.begin(), extra.end());
  const Config c = load_config(GRAINFLOW_SOURCE_DIR "/samples/brazil_nut.toml", ov);
  auto sim = testkit::simulation(c);
  testkit::run(*sim, steps);
  REQUIRE(sim->check_guards().empty());
  REQUIRE(sim->observe().sliding > 0);
  return sim->state_hash();
}

long sample_steps() { return std::getenv("GRAINFLOW_SHORT") ? 1500 : 5000; }

// A shaken, polydisperse bed of 400 grains with an intruder, thrown in with random velocities:
// contacts open, close, slide and turn from the first steps.
std::string shaken_random_bed(int dim, int seed) {
  return std::string(R"(
[simulation]
integrator = "verlet"
dimension = )") +
         std::to_string(dim) + R"(
[particles]
count = 400
polydispersity = 0.1
layout = "random"
seed = )" +
         std::to_string(seed) + R"(
intruder_factor = 2.5
velocity_spread = 0.2
[box]
width = 12.0
height = 60.0
)" + (dim == 3 ? "depth = 10.0\n" : "") +
         R"(
[shaking]
gamma = 1.5
period = 5.0
)";
}

}  // namespace

TEST_CASE("the Brazil-nut sample has one state hash on every backend and thread count", "[parallel][hash]") {
  const std::string integrator = GENERATE("verlet", "gear");
  // The sample's Verlet at t_c/10 for 5000 steps (settling and, from step 1000, shaking); Gear
  // at t_c/50 for 3000 steps (coarser than its stable t_c/200 in this bed, but deterministic all
  // the same, and the grains move enough to slide).
  const std::vector<std::string> base = {
      "simulation.integrator=\"" + integrator + "\"",
      std::string("simulation.dt_fraction=") + (integrator == "gear" ? "0.02" : "0.1"), "simulation.max_overlap=0.95"};
  const long steps = integrator == "gear" ? 3000 : sample_steps();
  auto with = [&](std::vector<std::string> v) {
    v.insert(v.end(), base.begin(), base.end());
    return v;
  };
  const std::uint64_t ref = run_sample(with({}), steps);
  std::map<std::string, std::uint64_t> got;
  for (int t : {1, 2, 4}) {
    got["tbb x" + std::to_string(t)] =
        run_sample(with({"parallel.backend=\"tbb\"", "parallel.threads=" + std::to_string(t)}), steps);
    got["openmp x" + std::to_string(t)] =
        run_sample(with({"parallel.backend=\"openmp\"", "parallel.threads=" + std::to_string(t)}), steps);
  }
  got["tbb x2 pair-twice"] =
      run_sample(with({"parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.force_mode=\"pair-twice\""}), steps);
  got["serial pair-twice"] = run_sample(with({"parallel.force_mode=\"pair-twice\""}), steps);
  got["openmp x2 dynamic,1"] = run_sample(
      with({"parallel.backend=\"openmp\"", "parallel.threads=2", "parallel.schedule=\"dynamic\"", "parallel.chunk=1"}),
      steps);
  got["tbb x2 simple"] = run_sample(
      with({"parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.partitioner=\"simple\"", "parallel.grain=32"}),
      steps);
  got["tbb x2 affinity concurrent"] =
      run_sample(with({"parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.partitioner=\"affinity\"",
                       "neighbours.cell_insertion=\"concurrent\""}),
                 steps);
  got["serial verlet-list"] = run_sample(with({"simulation.detector=\"verlet-list\""}), steps);
  for (auto& [name, h] : got) {
    CAPTURE(integrator, name, io::hex64(ref), io::hex64(h));
    CHECK(h == ref);
  }
}

TEST_CASE("a run of two materials has one state hash on every backend, force mode and instruction set",
          "[parallel][hash][materials]") {
  // The sample with a steel intruder (its own stiffness, friction and density; glass-steel
  // pairs by the mixing rule, its own floor friction) and a Hertz left wall: the
  // several-materials kernels and the wall loop of several laws.
  const std::vector<std::string> base = {
      "simulation.integrator=\"verlet\"", "simulation.max_overlap=0.95", "materials.steel.kn=3000.0",
      "materials.steel.friction=0.3",     "materials.steel.density=0.9", "particles.intruder_material=\"steel\"",
      "pairs.steel.bottom.friction=0.1",  "walls.left.law=\"hertz\"",    "walls.left.youngs_modulus=30000.0"};
  auto with = [&](std::vector<std::string> v) {
    v.insert(v.end(), base.begin(), base.end());
    return v;
  };
  const long steps = 2000;
  const std::uint64_t ref = run_sample(with({}), steps);
  const std::uint64_t one = run_sample({"simulation.integrator=\"verlet\"", "simulation.max_overlap=0.95"}, steps);
  CHECK(ref != one);  // the second material does act
  std::map<std::string, std::uint64_t> got;
  got["tbb x2"] = run_sample(with({"parallel.backend=\"tbb\"", "parallel.threads=2"}), steps);
  got["openmp x2"] = run_sample(with({"parallel.backend=\"openmp\"", "parallel.threads=2"}), steps);
  got["tbb x2 pair-twice"] =
      run_sample(with({"parallel.backend=\"tbb\"", "parallel.threads=2", "parallel.force_mode=\"pair-twice\""}), steps);
  got["serial sse2"] = run_sample(with({"parallel.simd=\"sse2\""}), steps);
  got["serial verlet-list"] = run_sample(with({"simulation.detector=\"verlet-list\""}), steps);
  for (auto& [name, h] : got) {
    CAPTURE(name, io::hex64(ref), io::hex64(h));
    CHECK(h == ref);
  }
}

TEST_CASE("100 repeated 2-thread runs of a dense system give one hash", "[parallel][stress]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends({"tbb", "openmp"})));
  const Config c = testkit::config(R"(
[particles]
count = 200
polydispersity = 0.2
layout = "random"
gap = 0.0
velocity_spread = 1.0
intruder_factor = 3.0
seed = 2
[box]
width = 20.0
[simulation]
integrator = "verlet"
[shaking]
gamma = 2.0
period = 3.0
[parallel]
grain = 16
partitioner = "simple"
schedule = "dynamic"
chunk = 1
)",
                                   testkit::backend_overrides(backend, 2));
  std::map<std::uint64_t, int> hashes;
  for (int r = 0; r < 100; ++r) {
    auto sim = testkit::simulation(c);
    testkit::run(*sim, 200);
    ++hashes[sim->state_hash()];
  }
  CAPTURE(backend);
  CHECK(hashes.size() == 1);
}

TEST_CASE("the wall candidate list changes no result", "[parallel][walls]") {
  // The shaken sample (Gamma 1.5: the floor travels ~20 radii per cycle, so the list is rebuilt
  // every few steps), with the energy budget on, tested against every grain every step.
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends({"serial", "tbb"})));
  const long steps = sample_steps();
  auto run = [&](bool list) {
    std::vector<std::string> ov = {"shaking.start_steps=1000", "output.vtk=false", "shaking.gamma=1.5",
                                   "simulation.energy_budget=true",
                                   std::string("neighbours.wall_list=") + (list ? "true" : "false")};
    for (auto& o : testkit::backend_overrides(backend)) ov.push_back(o);
    const Config c = load_config(GRAINFLOW_SOURCE_DIR "/samples/brazil_nut.toml", ov);
    auto sim = testkit::simulation(c);
    testkit::run(*sim, steps);
    REQUIRE(sim->check_guards().empty());
    return std::pair{sim->state_hash(), sim->observe()};
  };
  const auto [h_list, o_list] = run(true);
  const auto [h_all, o_all] = run(false);
  CAPTURE(backend, io::hex64(h_list), io::hex64(h_all));
  CHECK(o_list.wall_contacts > 0);
  CHECK(h_list == h_all);
  CHECK(o_list.energy.wall_work == o_all.energy.wall_work);
  CHECK(o_list.energy.normal_damping == o_all.energy.normal_damping);
  CHECK(o_list.energy.tangential_damping == o_all.energy.tangential_damping);
  CHECK(o_list.energy.sliding == o_all.energy.sliding);
  CHECK(o_list.wall_contacts == o_all.wall_contacts);
}

// The AVX2 state kernels' packed passes (the velocity Verlet corrector with direct sums, four
// particles per pass, and the displacement box) against the baseline's one-particle loops, on
// random state: every output bit equal, the box's bounds equal as values (the order in which
// particles meet the box may change only the sign of a zero bound), and the non-finite flag
// raised by both for a NaN or an infinity anywhere in x, v or w. n = 4 k + 3 leaves a tail.
template <int D>
void compare_state_kernels() {
  constexpr int RD = D == 2 ? 1 : 3;
  const std::size_t n = 4 * 25 + 3;
  std::mt19937_64 rng(17 + D);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  auto random = [&](std::size_t m) {
    std::vector<double> a(m);
    for (double& z : a) z = u(rng);
    return a;
  };
  struct State {
    std::vector<double> x, v, acc, angle, w, alpha, pf, pt;
  };
  const State start{random(D * n),  random(D * n),  random(D * n), random(RD * n),
                    random(RD * n), random(RD * n), random(D * n), random(RD * n)};
  const std::vector<double> uf = random(D * n), ut = random(RD * n), fw = random(D * n), tw = random(RD * n),
                            ref = random(D * n);
  std::vector<double> mass = random(n), inv_mass(n), inv_inertia = random(n);
  for (std::size_t i = 0; i < n; ++i) {
    mass[i] = std::abs(mass[i]) + 0.5;
    inv_mass[i] = 1.0 / mass[i];
  }
  // poison < n: that particle's last spin component (in_x: its last position component) is bad.
  auto run = [&](Isa isa, State s, std::size_t poison, double bad, bool in_x = false) {
    if (poison < n) (in_x ? s.x[D * poison + D - 1] : s.w[RD * poison + RD - 1]) = bad;
    CorrectArgs<D> a{};
    a.s.x = s.x.data();
    a.s.v = s.v.data();
    a.s.d2 = s.acc.data();
    a.s.q = s.angle.data();
    a.s.w = s.w.data();
    a.s.q2 = s.alpha.data();
    a.u_f = uf.data();
    a.u_t = ut.data();
    a.f_wall = fw.data();
    a.tau_wall = tw.data();
    a.mass = mass.data();
    a.inv_mass = inv_mass.data();
    a.inv_inertia = inv_inertia.data();
    a.pf = s.pf.data();
    a.pt = s.pt.data();
    for (int c = 0; c < D; ++c) a.g[c] = c == 1 ? -1.0 : 0.25 * c;
    a.dt = 0.01;
    a.gear = false;
    const bool flagged = state_kernels<D>(isa).correct(a, 0, n);
    PredictArgs pa{};
    pa.s = a.s;
    pa.x_ref = ref.data();
    pa.dt = 0.01;
    pa.gear = false;
    std::vector<double> box(2 * D + 1);
    for (int c = 0; c < D; ++c) {  // (as SimulationT::predict_block)
      box[2 * c] = std::numeric_limits<double>::infinity();
      box[2 * c + 1] = -std::numeric_limits<double>::infinity();
    }
    box[2 * D] = 0.0;
    state_kernels<D>(isa).predict(pa, 0, n, box.data());
    return std::tuple{s, flagged, box};
  };
  const auto bits = [](const std::vector<double>& a) {
    std::vector<std::uint64_t> o(a.size());
    std::memcpy(o.data(), a.data(), a.size() * sizeof(double));
    return o;
  };
  const auto [s0, f0, b0] = run(Isa::sse2, start, n, 0.0);
  const auto [s1, f1, b1] = run(Isa::avx2, start, n, 0.0);
  CHECK_FALSE(f0);
  CHECK_FALSE(f1);
  CHECK(bits(s1.x) == bits(s0.x));
  CHECK(bits(s1.v) == bits(s0.v));
  CHECK(bits(s1.acc) == bits(s0.acc));
  CHECK(bits(s1.w) == bits(s0.w));
  CHECK(bits(s1.angle) == bits(s0.angle));
  CHECK(bits(s1.alpha) == bits(s0.alpha));
  CHECK(bits(s1.pf) == bits(s0.pf));
  CHECK(bits(s1.pt) == bits(s0.pt));
  CHECK(b1 == b0);
  CHECK(b0[2 * D] > 0.0);
  // Each particle's each component in turn far out (+-10, beyond every other displacement):
  // the box's bound and largest |d|^2 must be that particle's, whichever lane it is in.
  for (std::size_t p = 0; p < 8; ++p)
    for (int c = 0; c < D; ++c)
      for (const double far : {10.0, -10.0}) {
        State s = start;
        s.x[D * p + c] = ref[D * p + c] + far;
        const auto [sa, fa, ba] = run(Isa::sse2, s, n, 0.0);
        const auto [sb, fb, bb] = run(Isa::avx2, s, n, 0.0);
        CAPTURE(p, c, far);
        CHECK(bb == ba);
        CHECK(std::abs(ba[2 * c + (far > 0 ? 1 : 0)] - far) < 1.0);  // (the step moves it a little)
        CHECK(ba[2 * D] > 80.0);
      }
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
    for (const std::size_t at : {std::size_t{0}, std::size_t{57}, n - 1}) {
      CAPTURE(bad, at);
      CHECK(std::get<1>(run(Isa::sse2, start, at, bad)));
      CHECK(std::get<1>(run(Isa::avx2, start, at, bad)));
      for (const Isa isa : {Isa::sse2, Isa::avx2}) {  // a bad position: flagged, and a non-finite box
        const auto [s, flagged, box] = run(isa, start, at, bad, true);
        CHECK(flagged);
        CHECK_FALSE(std::isfinite(box[2 * (D - 1)] + box[2 * (D - 1) + 1]));
      }
    }
}

TEST_CASE("the AVX2 state kernels' packed passes give the baseline's bits", "[parallel][simd]") {
  if (!cpu_has_avx2()) {
    WARN("this CPU has no AVX2: only the baseline kernels exist here");
    return;
  }
  compare_state_kernels<2>();
  compare_state_kernels<3>();
  // 3D orientations, four per pass: random unit quaternions turned by random spins (one at
  // rest, and one pass with a turn too large for the polynomial), bit for bit.
  const std::size_t n = 4 * 8 + 3;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> q(4 * n), w(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    double s2 = 0.0;
    for (int c = 0; c < 4; ++c) s2 += (q[4 * i + c] = u(rng)) * q[4 * i + c];
    for (int c = 0; c < 4; ++c) q[4 * i + c] /= std::sqrt(s2);
    for (int c = 0; c < 3; ++c) w[3 * i + c] = u(rng);
  }
  for (int c = 0; c < 3; ++c) w[3 * 5 + c] = 0.0;
  w[3 * 13 + 1] = 500.0;
  std::vector<double> qa = q, qb = q;
  state_kernels<3>(Isa::sse2).orient(qa.data(), w.data(), 0, n, 0.01);
  state_kernels<3>(Isa::avx2).orient(qb.data(), w.data(), 0, n, 0.01);
  CHECK(std::memcmp(qa.data(), qb.data(), qa.size() * sizeof(double)) == 0);
  CHECK(qa != q);
  CHECK(std::equal(qa.begin() + 20, qa.begin() + 24, q.begin() + 20));  // (particle 5, at rest)
}

TEST_CASE("the AVX2 and the baseline kernels give one hash", "[parallel][simd]") {
  if (!cpu_has_avx2()) {
    WARN("this CPU has no AVX2: only the baseline kernels exist here");
    return;
  }
  const std::string integrator = GENERATE("verlet", "gear");
  const std::string mode = GENERATE("slots", "pair-twice");
  const std::string energy = GENERATE("true", "false");
  auto run = [&](const std::string& simd) {
    const std::vector<std::string> ov = {
        "simulation.integrator=\"" + integrator + "\"",
        std::string("simulation.dt_fraction=") + (integrator == "gear" ? "0.02" : "0.1"),
        "simulation.max_overlap=0.95",
        "parallel.force_mode=\"" + mode + "\"",
        "simulation.energy_budget=" + energy,
        "parallel.simd=\"" + simd + "\""};
    const Config c = load_config(GRAINFLOW_SOURCE_DIR "/samples/brazil_nut.toml", [&] {
      auto v = ov;
      v.push_back("shaking.start_steps=500");
      v.push_back("output.vtk=false");
      return v;
    }());
    auto sim = testkit::simulation(c);
    REQUIRE(std::string(sim->kernels_name()) == simd);
    testkit::run(*sim, 1500);
    REQUIRE(sim->check_guards().empty());
    return std::pair{sim->state_hash(), sim->observe().energy.normal_damping};
  };
  const auto a = run("sse2");
  const auto b = run("avx2");
  CAPTURE(integrator, mode, energy, io::hex64(a.first), io::hex64(b.first));
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
}

TEST_CASE("rebuilding on displacement relative to the common drift changes no result", "[parallel][drift]") {
  // The shaken sample: the whole bed moves with its box, so the drift-relative check rebuilds
  // less often; the contacts, and so every bit of the state, must be the same.
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends({"serial", "tbb"})));
  auto run = [&](bool drift) {
    std::vector<std::string> ov = {"shaking.start_steps=1000", "output.vtk=false",
                                   std::string("neighbours.drift=") + (drift ? "true" : "false")};
    for (auto& o : testkit::backend_overrides(backend)) ov.push_back(o);
    auto sim = testkit::simulation(load_config(GRAINFLOW_SOURCE_DIR "/samples/brazil_nut.toml", ov));
    testkit::run(*sim, sample_steps());
    REQUIRE(sim->check_guards().empty());
    return std::tuple{sim->state_hash(), sim->rebuilds(), sim->observe().energy.wall_work};
  };
  const auto [h_drift, r_drift, w_drift] = run(true);
  const auto [h_abs, r_abs, w_abs] = run(false);
  CAPTURE(backend, io::hex64(h_drift), io::hex64(h_abs), r_drift, r_abs);
  CHECK(h_drift == h_abs);
  CHECK(w_drift == w_abs);
  CHECK(r_drift < r_abs);
}

TEST_CASE("3D: two materials and walls of other laws have one state hash on every backend",
          "[parallel][hash][materials][spheres]") {
  // The 3D sample's box (10^4 spheres) with a steel intruder, a Hertz floor and an EPSD front
  // wall, 1500 steps (the spheres have landed: about 20000 contacts, 6800 sliding): the
  // several-materials and mixed-wall kernels for D = 3.
  const std::vector<std::string> base = {"output.vtk=false",
                                         "materials.steel.kn=3000.0",
                                         "materials.steel.density=0.5",
                                         "particles.intruder_material=\"steel\"",
                                         "walls.bottom.law=\"hertz\"",
                                         "walls.bottom.youngs_modulus=20000.0",
                                         "walls.front.law=\"linear-epsd\"",
                                         "walls.front.rolling_friction=0.1"};
  auto hash = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> ov = base;
    ov.insert(ov.end(), extra.begin(), extra.end());
    const Config c = load_config(GRAINFLOW_SOURCE_DIR "/samples/brazil_nut_3d.toml", ov);
    auto sim = testkit::simulation_d<3>(c);
    testkit::run(*sim, 1500);
    REQUIRE(sim->check_guards().empty());
    REQUIRE(sim->observe().contacts > 10000);
    return sim->state_hash();
  };
  const std::uint64_t ref = hash({});
  for (const auto& b : testkit::backends({"tbb", "openmp"})) {
    const std::uint64_t h = hash(testkit::backend_overrides(b));
    CAPTURE(b, io::hex64(ref), io::hex64(h));
    CHECK(h == ref);
  }
}

// The packed pair kernel (engine/sim/kernels_packed.hpp, slot_forces_packed: four contacts in the
// lanes of one AVX2 register; with parallel.simd = "avx512", its candidates tested eight at a
// time) runs on every fused step without the energy budget, for the laws written for any lanes
// type (hertz in 2D and 3D, linear in 3D; linear 2D stays one contact at a time, and its row
// checks the AVX2 build of that). Its lanes must do the scalar kernel's
// operations in the scalar kernel's order: the same state, bit for bit, as the baseline build's
// one contact at a time, with contacts that slide (the Coulomb cap's selects) and turn (the 3D
// tangent-plane rescale).
TEST_CASE("the packed pair kernel gives the scalar kernel's bits for every packed law", "[parallel][simd]") {
  if (!cpu_has_avx2()) {
    WARN("this CPU has no AVX2: only the baseline kernels exist here");
    return;
  }
  const std::string law = GENERATE("linear", "hertz");
  const int dim = GENERATE(2, 3);
  const std::string bed = shaken_random_bed(dim, 5);
  auto run = [&](const std::string& simd) {
    const std::vector<std::string> ov = {"material.law=\"" + law + "\"", "walls.law=\"" + law + "\"",
                                         "simulation.energy_budget=false", "parallel.simd=\"" + simd + "\""};
    auto go = [&](auto sim) {
      REQUIRE(std::string(sim->kernels_name()) == simd);
      testkit::run(*sim, 600);
      REQUIRE(sim->check_guards().empty());
      return std::pair{sim->state_hash(), sim->observe().sliding};
    };
    const Config c = testkit::config(bed, ov);
    return dim == 2 ? go(testkit::simulation(c)) : go(testkit::simulation_d<3>(c));
  };
  const auto a = run("sse2");
  const auto b = run("avx2");
  CAPTURE(law, dim, io::hex64(a.first), io::hex64(b.first), a.second);
  CHECK(a.second > 0);
  CHECK(a.first == b.first);
  // AVX-512: the same packed kernel with the candidates tested eight at a time.
  if (cpu_has_avx512()) {
    const auto c = run("avx512");
    CAPTURE(io::hex64(c.first));
    CHECK(c.first == a.first);
  } else {
    WARN("this CPU has no AVX-512: the wide candidate test is not checked here");
  }
}

// Tiled direct sums (SimulationT::tile_forces): with several threads each thread's tile of rows
// sums U for the pairs inside it, and the pairs that cross into a later tile are evaluated
// first, in parts that any tile may claim. The sums keep the single block's order, so every
// thread count (a tile per thread: 2, 3, 4), backend, law, dimension and kernel (the packed one
// without the budget, the scalar one with it) must give the one-thread state and energy budget
// bit for bit. The crossings here are tens per tile boundary (the layout fills the box from the
// bottom, so ids follow height): 9 to 88, in one to six parts of 16 (the cut follows the tiles'
// measured times, so the count varies from run to run; the bits do not).
TEST_CASE("tiled direct sums give the single block's bits, crossings included", "[parallel][hash][tiles]") {
  const std::string law = GENERATE("linear", "hertz");
  const int dim = GENERATE(2, 3);
  const bool budget = GENERATE(false, true);
  const std::string bed = shaken_random_bed(dim, 7);
  struct Result {
    std::uint64_t hash;
    EnergyBudget energy;
    std::size_t tiles, crossings, contacts;
  };
  auto run = [&](const std::vector<std::string>& extra) {
    // (parallel.grain = 32: a tile is never smaller than the grain, and 400 grains at the default
    // 256 would be one tile)
    std::vector<std::string> ov = {"material.law=\"" + law + "\"", "walls.law=\"" + law + "\"", "output.vtk=false",
                                   std::string("simulation.energy_budget=") + (budget ? "true" : "false"),
                                   "parallel.grain=32"};
    ov.insert(ov.end(), extra.begin(), extra.end());
    auto go = [&](auto sim) {
      testkit::run(*sim, 2500);
      REQUIRE(sim->check_guards().empty());
      REQUIRE(sim->direct_sums());
      return Result{sim->state_hash(), sim->observe().energy, sim->tile_count(), sim->tile_crossings(),
                    sim->observe().contacts};
    };
    const Config c = testkit::config(bed, ov);
    return dim == 2 ? go(testkit::simulation(c)) : go(testkit::simulation_d<3>(c));
  };
  const Result ref = run({});
  CHECK(ref.tiles == 1);
  CHECK(ref.contacts > 200);
  for (const auto& backend : testkit::backends({"tbb", "openmp"}))
    for (int threads : {2, 3, 4}) {
      const Result r = run(testkit::backend_overrides(backend, threads));
      CAPTURE(law, dim, budget, backend, threads, r.crossings, ref.contacts, io::hex64(ref.hash), io::hex64(r.hash));
      CHECK(r.tiles == static_cast<std::size_t>(threads));
      CHECK(r.crossings > 0);  // (how many depends on where the measured times put the cut)
      CHECK(r.hash == ref.hash);
      CHECK(r.energy.normal_damping == ref.energy.normal_damping);
      CHECK(r.energy.tangential_damping == ref.energy.tangential_damping);
      CHECK(r.energy.sliding == ref.energy.sliding);
      CHECK(r.energy.wall_work == ref.energy.wall_work);
    }
}

// A fused tiled step corrects and predicts each tile's grains inside the forces loop
// (SimulationT::tile_rest). A force guard tripped in any tile must still stop the run with that
// step's corrected state, none of it predicted (as the untiled step does): the same step, the
// same state hash and the same message at 1, 2 and 3 threads. The bed falls onto the floor
// and the guard's limit is set below the overlaps it reaches there.
TEST_CASE("a guard tripped in a fused tiled step stops with that step's corrected state", "[parallel][tiles]") {
  const int dim = GENERATE(2, 3);
  const std::string bed = shaken_random_bed(dim, 7);
  struct Result {
    std::uint64_t hash;
    long steps;
    std::string guard;
    std::size_t tiles;
  };
  auto run = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> ov = {"output.vtk=false", "simulation.energy_budget=false", "parallel.grain=32",
                                   "simulation.max_overlap=0.03"};
    ov.insert(ov.end(), extra.begin(), extra.end());
    auto go = [&](auto sim) {
      long steps = 0;
      std::string guard;
      while (guard.empty() && steps < 4000) {
        sim->step(true);
        ++steps;
        guard = sim->check_guards();
      }
      return Result{sim->state_hash(), steps, guard, sim->tile_count()};
    };
    const Config c = testkit::config(bed, ov);
    return dim == 2 ? go(testkit::simulation(c)) : go(testkit::simulation_d<3>(c));
  };
  const Result ref = run({});
  REQUIRE_FALSE(ref.guard.empty());
  CHECK(ref.steps > 100);  // (the tiles have been cut by measured times by then)
  for (const auto& backend : testkit::backends({"tbb", "openmp"}))
    for (int threads : {2, 3}) {
      const Result r = run(testkit::backend_overrides(backend, threads));
      CAPTURE(dim, backend, threads, ref.steps, r.steps, ref.guard, io::hex64(ref.hash), io::hex64(r.hash));
      CHECK(r.tiles == static_cast<std::size_t>(threads));
      CHECK(r.steps == ref.steps);
      CHECK(r.guard == ref.guard);
      CHECK(r.hash == ref.hash);
    }
}
