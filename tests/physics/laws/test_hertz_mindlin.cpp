// The Hertz-Mindlin evaluator alone, against its formulas: F_n = (4/3) E* sqrt(R*) delta^(3/2)
// (Hertz 1882; Johnson, Contact Mechanics (1985), eq. 4.22), k_t = 8 G* sqrt(R* delta) (Mindlin
// 1949), E* = E / (2 (1 - nu^2)), G* = E / (4 (2 - nu)(1 + nu)) for two bodies of one material;
// and the damping calibration: the clamped scaled problem rebounds with the requested e.
#include <catch2/catch.hpp>

#include <cmath>

#include "algorithms/laws/hertz_mindlin.hpp"

using namespace grainflow;
using Law = HertzMindlin;

namespace {
ContactParams params(double e) {
  ContactParams p;
  p.youngs_modulus = 1e4;
  p.poisson = 0.3;
  p.restitution = e;
  p.mu = 0.5;
  Law::prepare(p);
  return p;
}
}  // namespace

TEST_CASE("Hertz: the quasi-static normal force against (4/3) E* sqrt(R*) delta^1.5", "[law][unit]") {
  const ContactParams p = params(0.9);
  const double r_eff = 0.5, es = 1e4 / (2.0 * (1.0 - 0.09));
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, r_eff);
  for (double delta : {1e-5, 1e-4, 1e-3, 1e-2}) {
    ContactGeometry<2> g{};
    g.n[0] = 1.0;
    g.delta = delta;  // no relative motion: the elastic force only
    Law::History<2> old{{0.0, 0.0}, 0.0}, next{};
    const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, 1e-4);
    CHECK(c.fn == Approx(4.0 / 3.0 * es * std::sqrt(r_eff) * std::pow(delta, 1.5)).epsilon(1e-12));
    CHECK(Law::stored_energy(p, pc, delta, next) ==
          Approx(0.4 * 4.0 / 3.0 * es * std::sqrt(r_eff) * std::pow(delta, 2.5)).epsilon(1e-12));
  }
}

TEST_CASE("Mindlin: the tangential stiffness 8 G* sqrt(R* delta)", "[law][unit]") {
  ContactParams p = params(1.0);  // no damping
  const double r_eff = 0.5, delta = 1e-3, gs = 1e4 / (4.0 * (2.0 - 0.3) * 1.3);
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, r_eff);
  ContactGeometry<2> g{};
  g.n[0] = 1.0;
  g.delta = delta;
  g.dv[1] = 0.01;  // sliding along y at 0.01 for one step of 1e-4
  Law::History<2> old{{0.0, 0.0}, 0.0}, next{};
  const ContactForce<2> c = Law::evaluate(p, pc, g, old, next, 1e-4);
  const double kt = 8.0 * gs * std::sqrt(r_eff * delta);
  CHECK(next.e[1] == Approx(kt * 1e-6).epsilon(1e-12));  // the spring's force kt s
  CHECK(c.ft[1] == Approx(-kt * 1e-6).epsilon(1e-12));
  CHECK(1.0 / next.inv_kt == Approx(kt).epsilon(1e-12));
  CHECK_FALSE(c.sliding);
}

TEST_CASE("Hertz damping: the calibrated scaled problem rebounds with the requested e", "[law][unit]") {
  CHECK(hertz_restitution(0.0) == Approx(1.0).epsilon(1e-6));  // elastic: energy kept (RK4)
  for (double e : {0.3, 0.5, 0.7, 0.9}) {
    const ContactParams p = params(e);
    CHECK(p.hertz_damping > 0.0);
    CHECK(hertz_restitution(p.hertz_damping) == Approx(e).epsilon(1e-6));
  }
  // Stronger damping, lower restitution.
  CHECK(params(0.3).hertz_damping > params(0.9).hertz_damping);
}

TEST_CASE("Hertz: the contact time 2.868 (m*^2 / (R* E*^2 v))^(1/5)", "[law][unit]") {
  ContactParams p = params(0.5);
  p.impact_speed = 2.0;
  const double es = 1e4 / (2.0 * 0.91);
  CHECK(Law::contact_time(p, 0.5, 0.5) == Approx(2.868 * std::pow(0.25 / (0.5 * es * es * 2.0), 0.2)).epsilon(1e-12));
}

TEST_CASE("Mindlin: a contact driven round a closed cycle never returns more work than it took", "[law][unit]") {
  // Passivity (the second law for an elastic contact): the overlap oscillates at twice the
  // frequency of a tangential displacement, u = b sin(theta + phi), delta = d0 (1 + a sin 2 theta),
  // with no damping (e = 1) and no slip (mu large). A spring whose stiffness follows
  // k_t = 8 G* sqrt(R* delta) at a fixed elongation returns int k_t(delta) u du per cycle, which
  // is negative for some phases (parametric pumping: energy from nothing); the law keeps the force
  // on loading and the elongation on unloading, so the work it takes over a cycle is >= 0 at
  // every phase.
  ContactParams p = params(1.0);
  p.mu = 1e6;
  const double r_eff = 0.5, d0 = 1e-3, a = 0.5, b = 1e-4;
  const Law::PairConstants pc = Law::pair_constants(p, 0.5, r_eff);
  const int steps = 20000;  // per cycle (theta from 0 to 2 pi)
  const double pi2 = 2.0 * 3.141592653589793, dt = 1.0 / steps;
  double worst_law = 1e300, worst_plain = 1e300;
  for (int k = 0; k < 16; ++k) {
    const double phi = pi2 * k / 16.0;
    Law::History<2> h{{0.0, 0.0}, 0.0};
    double w_law = 0.0, w_plain = 0.0, e_start = 0.0;
    for (int cycle = 0; cycle < 3; ++cycle) {
      if (cycle == 1) w_law = w_plain = 0.0, e_start = Law::tangential_energy(p, h);
      for (int n = 0; n < steps; ++n) {
        const double t0 = pi2 * n / steps, t1 = pi2 * (n + 1) / steps, tm = 0.5 * (t0 + t1);
        const double du = b * (std::sin(t1 + phi) - std::sin(t0 + phi));
        ContactGeometry<2> g{};
        g.n[0] = 1.0;
        g.delta = d0 * (1.0 + a * std::sin(2.0 * tm));
        g.dv[1] = du / dt;  // side i moves along the tangent by du in this step
        Law::History<2> next{};
        const ContactForce<2> c = Law::evaluate(p, pc, g, h, next, dt);
        w_law += -c.ft[1] * du;  // the work the driver does on the contact
        const double kt = pc.kt_coef * std::sqrt(g.delta);
        w_plain += kt * b * std::sin(tm + phi) * du;  // k_t(delta) u du of the plain spring
        h = next;
      }
    }
    const double scale = 0.5 * pc.kt_coef * std::sqrt(d0) * b * b;  // the spring's energy scale
    CAPTURE(phi, w_law / scale, w_plain / scale, (Law::tangential_energy(p, h) - e_start) / scale);
    CHECK(w_law >= -1e-9 * scale);  // over two closed cycles
    worst_law = std::min(worst_law, w_law / scale);
    worst_plain = std::min(worst_plain, w_plain / scale);
  }
  INFO("worst work per 2 cycles: law " << worst_law << ", plain spring " << worst_plain);
  CHECK(worst_plain < -0.01);  // the test's premise: without the rescale it would fail
}
