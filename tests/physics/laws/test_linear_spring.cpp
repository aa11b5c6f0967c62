// The linear spring-dashpot evaluator alone (no time integration): forces, torques, history and
// energies of two or three particles against the formulas of the law
//   F_n = max(0, k_n delta - gamma_n v_n), gamma_n = 2 zeta sqrt(k_n m_eff)   (Kelvin-Voigt)
//   s = s_old - (s_old . n) n + v_t dt, F_t = -k_t s - gamma_t v_t, |F_t| <= mu F_n
//                                                         (Cundall & Strack, Geotechnique 1979)
//   v_t = dv - (r_i w_i + r_j w_j) x n - v_n n,  tau_i = -r_i n x F_t,  tau_j = -r_j n x F_t
// and t_c = pi / sqrt(k_n / m_eff) (physics.md, "Normal force").
#include <catch2/catch.hpp>

#include <cmath>

#include "algorithms/laws/linear_spring.hpp"
#include "algorithms/laws/registry.hpp"

using namespace grainflow;
using Law = LinearSpringDashpot;

namespace {

ContactParams params() {
  ContactParams p;
  p.kn = 1000.0;
  p.kt = 750.0;
  p.zeta = 0.5;
  p.gamma_t = 2.0;
  p.mu = 0.5;
  return p;
}

ContactGeometry<2> geometry2(double nx, double ny, double delta, double dvx, double dvy, double spin) {
  ContactGeometry<2> g;
  g.n[0] = nx;
  g.n[1] = ny;
  g.delta = delta;
  g.dv[0] = dvx;
  g.dv[1] = dvy;
  g.spin.s = spin;
  return g;
}

}  // namespace

TEST_CASE("linear law: normal force of an approaching pair is k_n delta - gamma_n v_n along n", "[law][unit]") {
  const ContactParams p = params();
  const double m_eff = 0.5;
  const Law::PairConstants pc = Law::pair_constants(p, m_eff, 0.5);
  CHECK(pc.gamma_n == Approx(2.0 * 0.5 * std::sqrt(1000.0 * 0.5)).epsilon(1e-15));
  // n = (0.6, 0.8) from j to i; i moves towards j at speed 0.3 along n: v_n = -0.3.
  const auto g = geometry2(0.6, 0.8, 0.01, -0.18, -0.24, 0.0);
  Law::History<2> old{{0.0, 0.0}}, next{};
  const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, 1e-3);
  const double fn = 1000.0 * 0.01 + pc.gamma_n * 0.3;
  CHECK(c.fn == Approx(fn).epsilon(1e-14));
  CHECK(c.f[0] == Approx(fn * 0.6).epsilon(1e-14));
  CHECK(c.f[1] == Approx(fn * 0.8).epsilon(1e-14));
  CHECK(c.ft[0] == 0.0);
  CHECK(c.ft[1] == 0.0);
  CHECK_FALSE(c.sliding);
}

TEST_CASE("linear law: the dashpot never pulls (force clamped to repulsion)", "[law][unit]") {
  const ContactParams p = params();
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  // Separating fast: k_n delta - gamma_n v_n < 0.
  const auto g = geometry2(1.0, 0.0, 0.001, 5.0, 0.0, 0.0);
  Law::History<2> old{{0.0, 0.0}}, next{};
  const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, 1e-3);
  CHECK(c.fn == 0.0);
  CHECK(c.f[0] == 0.0);
}

TEST_CASE("linear law: tangential spring, damping and torques of a sticking contact", "[law][unit]") {
  const ContactParams p = params();
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  const double dt = 1e-3, ri = 1.0, rj = 0.5, wi = 0.2, wj = -0.4;
  const double spin = wi * ri + wj * rj;  // = 0
  // n = x; i slides along +y at 0.1 relative to j; spins cancel.
  const auto g = geometry2(1.0, 0.0, 0.02, 0.0, 0.1, spin);
  Law::History<2> old{{0.0, 0.001}}, next{};
  const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, dt);
  const double s = 0.001 + 0.1 * dt;
  CHECK(next.s[0] == 0.0);
  CHECK(next.s[1] == Approx(s).epsilon(1e-14));
  CHECK(c.ft[1] == Approx(-750.0 * s - 2.0 * 0.1).epsilon(1e-14));
  CHECK_FALSE(c.sliding);  // |F_t| = 0.95 < mu F_n = 10
  // Torques: tau = -r n x F_t (z component n_x F_t,y - n_y F_t,x).
  const TorqueFactor<2> t = torque_factor<2>(g.n, c.ft);
  CHECK(-(ri * t.t) == Approx(-ri * c.ft[1]).epsilon(1e-15));
  CHECK(-(rj * t.t) == Approx(-rj * c.ft[1]).epsilon(1e-15));
}

TEST_CASE("linear law: rotation enters as dv - (r_i w_i + r_j w_j) x n", "[law][unit]") {
  ContactParams p = params();
  p.gamma_t = 0.0;
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  // n = x, no translation, i spins +1 (r_i = 1), j at rest: i's contact point (at -r_i n) moves
  // at w k x (-r_i n) = (0, -1): v_t,y = -1, so the spring grows by -dt along y.
  const auto g = geometry2(1.0, 0.0, 0.01, 0.0, 0.0, 1.0 * 1.0);
  Law::History<2> old{{0.0, 0.0}}, next{};
  Law::evaluate(p, pc, g, old, next, 1e-3);
  CHECK(next.s[1] == Approx(-1e-3).epsilon(1e-14));
}

TEST_CASE("linear law: the spring is turned into the tangent line and capped on slip", "[law][unit]") {
  ContactParams p = params();
  p.gamma_t = 0.0;
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  // An old spring with a normal part: only its tangential part survives.
  const auto g = geometry2(0.0, 1.0, 0.001, 0.0, 0.0, 0.0);
  Law::History<2> old{{0.002, 0.5}}, next{};
  const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, 1e-3);
  CHECK(next.s[1] == 0.0);
  // k_t |s| = 1.5 > mu F_n = 0.5 * (1000 * 0.001) = 0.5: sliding, |F_t| = mu F_n, spring rescaled.
  CHECK(c.sliding);
  CHECK(std::abs(c.ft[0]) == Approx(0.5 * c.fn).epsilon(1e-14));
  CHECK(c.ft[0] < 0.0);
  CHECK(next.s[0] == Approx(-c.ft[0] / 750.0).epsilon(1e-14));
}

TEST_CASE("linear law: stored energy, elastic force and contact time", "[law][unit]") {
  const ContactParams p = params();
  Law::History<2> h{{0.003, -0.004}};
  CHECK(Law::stored_energy(p, Law::pair_constants(p, 0.5, 0.5), 0.02, h) ==
        Approx(0.5 * 1000.0 * 0.02 * 0.02 + 0.5 * 750.0 * 25e-6).epsilon(1e-14));
  CHECK(Law::tangential_energy(p, h) == Approx(0.5 * 750.0 * 25e-6).epsilon(1e-14));
  CHECK(Law::elastic_normal_force(p, Law::pair_constants(p, 0.5, 0.5), 0.02) == Approx(20.0).epsilon(1e-15));
  CHECK(Law::contact_time(p, 0.5, 0.5) == Approx(M_PI / std::sqrt(1000.0 / 0.5)).epsilon(1e-15));
}

TEST_CASE("linear law in 3D: same normal force, tangential velocity with the spin vector", "[law][unit]") {
  ContactParams p = params();
  p.gamma_t = 0.0;
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  ContactGeometry<3> g{};
  g.n[2] = 1.0;  // n = z
  g.delta = 0.01;
  g.dv[2] = -0.3;
  // spin vector r_i w_i + r_j w_j = (0, 2, 0): (0,2,0) x z = (2, 0, 0), v_t = -(2, 0, 0).
  g.spin.s[1] = 2.0;
  Law::History<3> old{{0.0, 0.0, 0.0}}, next{};
  const ContactForce<3> c = Law::evaluate(p, pc, g, old, next, 1e-3);
  CHECK(c.fn == Approx(1000.0 * 0.01 + pc.gamma_n * 0.3).epsilon(1e-14));
  CHECK(c.f[2] == Approx(c.fn).epsilon(1e-14));
  CHECK(next.s[0] == Approx(-2e-3).epsilon(1e-14));
  CHECK(next.s[1] == 0.0);
  CHECK(next.s[2] == 0.0);
  // tau_i = -r_i n x F_t: n x (F_t,x, 0, 0) = (0, F_t,x, 0).
  const TorqueFactor<3> t = torque_factor<3>(g.n, c.ft);
  CHECK(t.t[0] == 0.0);
  CHECK(t.t[1] == Approx(c.ft[0]).epsilon(1e-15));
  CHECK(t.t[2] == 0.0);
}

TEST_CASE("3D: a rigidly rotating pair keeps its tangential spring (the frame turns, not just a projection)",
          "[law][unit]") {
  // A pair turning rigidly about z by 0.01 rad per step (no relative motion at the contact point:
  // v_t = 0) for 100 steps: the spring, perpendicular to the normal and in the rotation plane,
  // must turn with it, keeping its length: s_100 = R(1 rad) s_0 (the plain projection keeps
  // cos(0.01)^100 = 0.995 of it and the test would fail by 5e-3). Sources: Luding, Granular
  // Matter 10 (2008) sec. 2.2.1; the rescaled projection is LAMMPS pair granular's.
  ContactParams p = params();
  p.mu = 1e9;  // no Coulomb cap: the spring alone
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, 0.5);
  Law::History<3> h{{0.01, 0.0, 0.0}}, next{};
  const double step = 0.01;
  for (int k = 1; k <= 100; ++k) {
    ContactGeometry<3> g{};
    g.n[0] = -std::sin(step * k);
    g.n[1] = std::cos(step * k);
    g.delta = 0.01;
    (void)Law::evaluate(p, pc, g, h, next, 1e-3);
    h = next;
  }
  CHECK(std::hypot(h.s[0], h.s[1], h.s[2]) == Approx(0.01).epsilon(1e-12));
  CHECK(h.s[0] == Approx(0.01 * std::cos(1.0)).epsilon(1e-12));
  CHECK(h.s[1] == Approx(0.01 * std::sin(1.0)).epsilon(1e-12));
  CHECK(h.s[2] == 0.0);
}

TEST_CASE("law registry: every law has a name, parameters and a dispatch", "[law][unit]") {
  for (const LawInfo& l : laws) {
    CHECK(std::string(l.name).size() > 0);
    CHECK(l.param_count > 0);
    const char* name = with_law(l.kind, [](auto law) { return decltype(law)::name; });
    CHECK(std::string(name) == l.name);
  }
}
