// Hertz-Mindlin: the elastic normal force of two spheres (Hertz 1882), F_n = (4/3) E* sqrt(R*)
// delta^(3/2), a Mindlin tangential spring of stiffness k_t = 8 G* sqrt(R* delta) (Mindlin 1949,
// no-slip; loaded incrementally, its force rescaled with k_t when the contact shrinks), viscous
// damping that scales like the contact stiffness (Tsuji, Tanaka & Ishida, Powder Technol. 71
// (1992)): C sqrt(K m*) delta^(1/4) in the normal, so that the restitution
// does not depend on the impact speed, and the Coulomb cap. The normal force is clamped to
// repulsion. The damping coefficient is not Tsuji's closed form but the value that gives the
// requested restitution e exactly for this clamped model: the normal problem in units of
// L = (m* v0^2 / K)^(2/5) and T = L / v0 is u'' = -max(0, u^(3/2) + c u^(1/4) u'), with one
// parameter c whatever v0 and the material; prepare() solves e(c) = e by bisection (RK4).
// In 2D the same formulas are used for disks (common practice, not 2D elasticity).
// E* and G* are those of two bodies of the law's material (1/E* = 2 (1 - nu^2) / E,
// G* = E / (4 (2 - nu)(1 + nu))); R* = r_i r_j / (r_i + r_j), or r against a wall.
#pragma once

#include <algorithm>
#include <cmath>

#include "algorithms/laws/contact.hpp"
#include "algorithms/laws/linear_spring.hpp"
#include "engine/core/math.hpp"

namespace grainflow {

// The restitution of the clamped Hertzian dashpot u'' = -max(0, u^1.5 + c u^0.25 u'),
// u(0) = 0, u'(0) = 1 (RK4 in the scaled time; the contact lasts about 3.2).
inline double hertz_restitution(double c) {
  auto accel = [c](double u, double du) {
    if (u <= 0.0) return 0.0;
    const double f = u * std::sqrt(u) + c * std::sqrt(std::sqrt(u)) * du;
    return f > 0.0 ? -f : 0.0;
  };
  double u = 0.0, du = 1.0;
  const double h = 2e-4;
  for (int k = 0; k < 200000; ++k) {
    const double k1u = du, k1v = accel(u, du);
    const double k2u = du + 0.5 * h * k1v, k2v = accel(u + 0.5 * h * k1u, du + 0.5 * h * k1v);
    const double k3u = du + 0.5 * h * k2v, k3v = accel(u + 0.5 * h * k2u, du + 0.5 * h * k2v);
    const double k4u = du + h * k3v, k4v = accel(u + h * k3u, du + h * k3v);
    const double un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u);
    const double dn = du + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (un <= 0.0 && k > 0) {
      // Linear interpolation of the crossing: the exit speed at u = 0.
      const double s = u / (u - un);
      return -(du + s * (dn - du));
    }
    u = un;
    du = dn;
  }
  return 0.0;  // stuck (no rebound)
}

struct HertzMindlin {
  static constexpr const char* name = "hertz";
  using Params = ContactParams;
  template <int D, class T = double>
  struct History {
    T e[D];    // the tangential spring's elastic force (kt times its elongation)
    T inv_kt;  // 1 / the stiffness it was loaded with (its stored energy e^2 / (2 kt))
  };
  template <class T = double>
  struct PairConstantsT {
    T kn_coef;  // K = (4/3) E* sqrt(R*): F_n,el = K delta^(3/2)
    T cn;       // normal damping: c sqrt(K m*), times delta^(1/4)
    T kt_coef;  // 8 G* sqrt(R*): k_t = kt_coef sqrt(delta)
    T ct;       // tangential damping: c sqrt(kt_coef m*), times delta^(1/4)
  };
  using PairConstants = PairConstantsT<>;
  static constexpr bool packed = true;  // evaluate is written for any lanes type

  static double e_star(const Params& p) { return p.youngs_modulus / (2.0 * (1.0 - p.poisson * p.poisson)); }
  static double g_star(const Params& p) { return p.youngs_modulus / (4.0 * (2.0 - p.poisson) * (1.0 + p.poisson)); }
  // Two materials a and b (refining the generic harmonic means of mix_params): the contact of
  // two elastic bodies has 1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b and
  // 1/G* = 2 (2 - nu_a)(1 + nu_a)/E_a + 2 (2 - nu_b)(1 + nu_b)/E_b (Johnson, Contact Mechanics
  // (1985), 4.2 and 7.2). The pair gets the one-material E and nu that give both: with
  // rho = G*/E*, nu = (4 rho - 1)/(2 rho - 1) and E = 2 E* (1 - nu^2) (rho lies in (1/6, 1/4],
  // so nu in [0, 0.5)). A [pairs.A.B] table shows and takes these two values.
  static void mix(Params& out, const Params& a, const Params& b) {
    const double es =
        1.0 / ((1.0 - a.poisson * a.poisson) / a.youngs_modulus + (1.0 - b.poisson * b.poisson) / b.youngs_modulus);
    const double gs = 1.0 / (2.0 * (2.0 - a.poisson) * (1.0 + a.poisson) / a.youngs_modulus +
                             2.0 * (2.0 - b.poisson) * (1.0 + b.poisson) / b.youngs_modulus);
    const double rho = gs / es;
    out.poisson = std::max(0.0, (4.0 * rho - 1.0) / (2.0 * rho - 1.0));
    out.youngs_modulus = 2.0 * es * (1.0 - out.poisson * out.poisson);
  }

  // The damping constant c of the requested restitution (bisection on the decreasing e(c)).
  static void prepare(Params& p) {
    if (p.restitution >= 1.0) {
      p.hertz_damping = 0.0;
      return;
    }
    // The solve takes about 0.25 s; a run asks it for every (wall, material) and material pair,
    // mostly with one restitution: the last answer is kept (the same bits as solving again).
    thread_local double last_e = -1.0, last_c = 0.0;
    if (p.restitution == last_e) {
      p.hertz_damping = last_c;
      return;
    }
    double lo = 0.0, hi = 1.0;
    while (hertz_restitution(hi) > p.restitution && hi < 1e3) hi *= 2.0;
    for (int k = 0; k < 60; ++k) {
      const double mid = 0.5 * (lo + hi);
      (hertz_restitution(mid) > p.restitution ? lo : hi) = mid;
    }
    p.hertz_damping = 0.5 * (lo + hi);
    last_e = p.restitution;
    last_c = p.hertz_damping;
  }

  static PairConstants pair_constants(const Params& p, double m_eff, double r_eff) {
    PairConstants c;
    c.kn_coef = 4.0 / 3.0 * e_star(p) * std::sqrt(r_eff);
    c.cn = p.hertz_damping * std::sqrt(c.kn_coef * m_eff);
    c.kt_coef = 8.0 * g_star(p) * std::sqrt(r_eff);
    c.ct = p.hertz_damping * std::sqrt(c.kt_coef * m_eff);
    return c;
  }

  // The elastic Hertz contact time at the expected largest impact speed v (impact_speed):
  // t = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (Johnson, Contact Mechanics (1985), 11.4), the
  // shortest of the run (faster impacts are shorter).
  static double contact_time(const Params& p, double m_eff, double r_eff) {
    const double es = e_star(p);
    return 2.868 * std::pow(m_eff * m_eff / (r_eff * es * es * p.impact_speed), 0.2);
  }

  static bool can_slide(const Params& p) { return p.mu > 0; }

  static double elastic_normal_force(const Params&, const PairConstants& c, double delta) {
    return delta > 0 ? c.kn_coef * delta * std::sqrt(delta) : 0.0;
  }
  template <int D>
  static double tangential_energy(const Params&, const History<D>& h) {
    double e2 = h.e[0] * h.e[0];
    for (int k = 1; k < D; ++k) e2 += h.e[k] * h.e[k];
    return 0.5 * h.inv_kt * e2;
  }
  template <int D>
  static double tangential_energy_change(const Params& p, const History<D>& next, const History<D>& old) {
    return tangential_energy(p, next) - tangential_energy(p, old);
  }
  // (2/5) K delta^(5/2), the work of the Hertz force, plus the tangential spring's energy.
  template <int D>
  static double stored_energy(const Params& p, const PairConstants& c, double delta, const History<D>& h) {
    const double el = delta > 0 ? 0.4 * c.kn_coef * delta * delta * std::sqrt(delta) : 0.0;
    return el + tangential_energy(p, h);
  }

  template <int D, class T = double>
  __attribute__((always_inline)) static ContactForce<D, T> evaluate(const Params& p, const PairConstantsT<T>& pc,
                                                                    const ContactGeometry<D, T>& g,
                                                                    const History<D, T>& old, History<D, T>& next,
                                                                    double dt) {
    ContactForce<D, T> o;
    const T vn = normal_velocity(g);
    const T sd = lanes::sqrt(g.delta), qd = lanes::sqrt(sd);  // delta^(1/2), delta^(1/4)
    const T fn_raw = pc.kn_coef * g.delta * sd - pc.cn * qd * vn;
    o.fn = lanes::select(fn_raw > 0.0, fn_raw, lanes::splat<T>(0.0));
    const T kt = pc.kt_coef * sd, gt = pc.ct * qd;
    // The stiffness grows and shrinks with the contact radius. The spring is kept as its force:
    // loading (kt above the step before's) keeps the force, unloading scales it with kt
    // (keep = kt / kt_old). The stored E_t = e^2 / (2 kt) then never grows without tangential
    // work (the contact is passive; LAMMPS's mindlin_rescale/force). A spring that kept its
    // elongation whatever kt did (F = kt(delta) s) creates energy when the normal load
    // oscillates at twice the tangential frequency in a suitable phase
    // (tests/physics/laws/test_hertz_mindlin.cpp: the driven cycle). The one division, 1 / kt
    // for the next step, is off the force's path.
    const T kr = kt * old.inv_kt;
    const T keep = lanes::select(kr < 1.0, kr, lanes::splat<T>(1.0));  // std::min(1.0, kr), bit for bit
    tangential_spring_force<D, T>(g, vn, old.e, keep, kt, gt, p.mu, dt, o, next.e);
    next.inv_kt = 1.0 / kt;
    return o;
  }
};

}  // namespace grainflow
