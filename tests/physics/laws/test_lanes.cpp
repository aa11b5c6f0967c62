// The lanes vocabulary (engine/core/lanes.hpp): a law evaluated on four contacts at once in a
// Pack4 gives, in every lane, the bits of the same law evaluated on that contact alone with
// double. Random contacts (unit normals, overlaps, relative and spin velocities, springs that
// hold, slide and need turning), in 2D and 3D, for both packed laws (linear, hertz). The claim
// rests on IEEE 754: +, -, *, / and sqrt are correctly rounded in every lane as in scalar code,
// and selects pick a lane's value without touching it. (tests/parallel/test_backends.cpp checks
// the same through whole runs with the AVX2 kernels.)
#include <catch2/catch.hpp>

#include <cstring>
#include <random>

#include "algorithms/laws/hertz_mindlin.hpp"
#include "algorithms/laws/linear_spring.hpp"

using namespace grainflow;

#if GRAINFLOW_LANES_PACK4
namespace {

using lanes::Pack4;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <class Law, int D>
void check_lanes(const typename Law::Params& p, std::uint32_t seed) {
  using H1 = typename Law::template History<D>;
  using H4 = typename Law::template History<D, Pack4>;
  using C1 = typename Law::PairConstants;
  using C4 = typename Law::template PairConstantsT<Pack4>;
  constexpr int hs = sizeof(H1) / sizeof(double), cs = sizeof(C1) / sizeof(double);
  constexpr int R = rot_dofs<D>;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int sliding = 0, holding = 0;
  for (int round = 0; round < 200; ++round) {
    ContactGeometry<D> g1[4];
    H1 old1[4];
    C1 c1[4];
    ContactGeometry<D, Pack4> g4;
    H4 old4;
    C4 c4;
    for (int l = 0; l < 4; ++l) {
      double n2 = 0.0;
      for (int c = 0; c < D; ++c) {
        g1[l].n[c] = u(rng);
        n2 += g1[l].n[c] * g1[l].n[c];
      }
      for (int c = 0; c < D; ++c) g1[l].n[c] /= std::sqrt(n2);
      g1[l].delta = 0.02 * (1.0 + u(rng));
      for (int c = 0; c < D; ++c) g1[l].dv[c] = u(rng);
      if constexpr (D == 2)
        g1[l].spin.s = u(rng);
      else
        for (int c = 0; c < 3; ++c) g1[l].spin.s[c] = u(rng);
      for (int c = 0; c < R; ++c) g1[l].w_rel[c] = 0.0;
      // Springs from none to well past the Coulomb cap, not in the tangent plane (turned).
      double* h = reinterpret_cast<double*>(&old1[l]);
      const double scale = round % 4 == 0 ? 0.0 : (round % 4) * 0.02;
      for (int c = 0; c < D; ++c) h[c] = scale * u(rng);
      if constexpr (hs > D) h[D] = 1.0 / (1000.0 * (1.5 + u(rng)));  // hertz: 1 / k_t of the last step
      c1[l] = Law::pair_constants(p, 0.5 + 0.25 * u(rng), 0.5 + 0.1 * u(rng));
    }
    auto pack = [](auto get) { return Pack4{get(0), get(1), get(2), get(3)}; };
    for (int c = 0; c < D; ++c) {
      g4.n[c] = pack([&](int l) { return g1[l].n[c]; });
      g4.dv[c] = pack([&](int l) { return g1[l].dv[c]; });
    }
    g4.delta = pack([&](int l) { return g1[l].delta; });
    if constexpr (D == 2)
      g4.spin.s = pack([&](int l) { return g1[l].spin.s; });
    else
      for (int c = 0; c < 3; ++c) g4.spin.s[c] = pack([&](int l) { return g1[l].spin.s[c]; });
    for (int c = 0; c < hs; ++c)
      reinterpret_cast<Pack4*>(&old4)[c] = pack([&](int l) { return reinterpret_cast<const double*>(&old1[l])[c]; });
    for (int c = 0; c < cs; ++c)
      reinterpret_cast<Pack4*>(&c4)[c] = pack([&](int l) { return reinterpret_cast<const double*>(&c1[l])[c]; });
    H4 next4;
    const ContactForce<D, Pack4> f4 = Law::evaluate(p, c4, g4, old4, next4, 0.001);
    for (int l = 0; l < 4; ++l) {
      H1 next1;
      const ContactForce<D> f1 = Law::evaluate(p, c1[l], g1[l], old1[l], next1, 0.001);
      CAPTURE(round, l, D, Law::name);
      CHECK(same_bits(f1.fn, f4.fn[l]));
      for (int c = 0; c < D; ++c) {
        CHECK(same_bits(f1.f[c], f4.f[c][l]));
        CHECK(same_bits(f1.ft[c], f4.ft[c][l]));
      }
      CHECK(f1.sliding == (f4.sliding[l] != 0));
      for (int c = 0; c < hs; ++c)
        CHECK(same_bits(reinterpret_cast<const double*>(&next1)[c], reinterpret_cast<const Pack4*>(&next4)[c][l]));
      (f1.sliding ? sliding : holding) += 1;
    }
  }
  CHECK(sliding > 50);  // both branches of every select were taken
  CHECK(holding > 50);
}

}  // namespace

TEST_CASE("lanes: a packed law gives each lane the bits of the law on one contact", "[physics][laws][lanes]") {
  ContactParams p;
  p.kn = 1000.0;
  p.kt = 750.0;
  p.zeta = 0.7;
  p.gamma_t = 1.5;
  p.mu = 0.5;
  HertzMindlin::prepare(p);
  check_lanes<LinearSpringDashpot, 2>(p, 1);
  check_lanes<LinearSpringDashpot, 3>(p, 2);
  check_lanes<HertzMindlin, 2>(p, 3);
  check_lanes<HertzMindlin, 3>(p, 4);
}
#else
TEST_CASE("lanes: a packed law gives each lane the bits of the law on one contact", "[physics][laws][lanes]") {
  WARN("this build has no Pack4 lanes (not x86-64 GCC/Clang, or GRAINFLOW_NO_AVX2_KERNELS)");
}
#endif
