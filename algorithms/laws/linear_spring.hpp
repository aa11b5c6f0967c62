// The paper's law: linear spring-dashpot (Kelvin-Voigt) normal force clamped to repulsion,
// Cundall-Strack tangential spring with viscous tangential damping, Coulomb cap. One
// evaluator shared by grain-grain and grain-wall contacts.
//   F_n = max(0, k_n delta - gamma_n v_n),  gamma_n = 2 zeta sqrt(k_n m_eff)
//   s <- s projected onto the tangent plane + v_t dt,  F_t = -k_t s - gamma_t v_t,
//   |F_t| <= mu F_n (on slip the spring is rescaled to carry the capped force).
// Sources: Cundall & Strack, Geotechnique 29 (1979); Schwager & Poschel, Granular Matter 9
// (2007) for the clamped dashpot's restitution; the paper (../shared/reference/paper.txt).
#pragma once

#include <cmath>

#include "algorithms/laws/contact.hpp"
#include "engine/core/math.hpp"

namespace grainflow {

struct ContactParams {
  double kn = 1000.0;  // normal stiffness
  double kt = 750.0;   // tangential stiffness
  double zeta = 1.0;   // normal damping ratio: gamma_n = 2 zeta sqrt(kn m_eff); 1 = critical
  // > 0: gamma_n = damping_per_mass m_eff instead (LAMMPS gran/hooke's gamma_n, per unit
  // effective mass: the damping ratio then varies as sqrt(m_eff) from pair to pair).
  double damping_per_mass = 0.0;
  double gamma_t = 0.0;  // tangential viscous damping coefficient (force per velocity)
  double mu = 0.5;       // Coulomb friction coefficient
  // Hertz-Mindlin (algorithms/laws/hertz_mindlin.hpp).
  double youngs_modulus = 1e5;  // E, force per area (2D: per length)
  double poisson = 0.3;         // nu
  double restitution = 0.5;     // e of a head-on impact, whatever the speed
  double impact_speed = 1.0;    // the largest expected impact speed: it sets the time step
  double hertz_damping = 0.0;   // derived from restitution by HertzMindlin::prepare
  // The lever arms of every law (engine/sim/kernels_impl.hpp pair_core and the wall loop), set
  // from material.lever_arm for all contacts alike: 0.5, the contact point (r - delta/2 for a
  // pair, the centre's distance to the wall for a wall contact); 0, the full radius (LAMMPS
  // gran/* and fix wall/gran, LIGGGHTS), whose pair torques leave delta x F_t per contact.
  double lever_overlap = 0.5;
  // Rolling resistance (algorithms/laws/rolling.hpp).
  double rolling_friction = 0.0;  // mu_r: the couple is at most mu_r R* F_n
  double rolling_damping = 0.3;   // eta_r of the EPSD rolling dashpot (Ai et al. 2011: 0.3)
};

struct LinearSpringDashpot {
  static constexpr const char* name = "linear";
  using Params = ContactParams;
  // The tangential spring elongation.
  template <int D, class T = double>
  struct History {
    T s[D];
  };
  template <class T = double>
  struct PairConstantsT {
    T gamma_n;  // normal damping coefficient of the pair
  };
  using PairConstants = PairConstantsT<>;
  static constexpr bool packed = true;  // evaluate is written for any lanes type
  // ... but packed in 3D only: the 2D one-contact kernel is short enough that gathering and
  // scattering four lanes costs more than the latency it hides (the shaken sample, 1 thread,
  // 5 interleaved rounds: forces 0.329 s one contact at a time, 0.374 s packed).
  static constexpr int packed_from_dimension = 3;

  // Nothing to derive from the parameters once.
  static void prepare(Params&) {}

  // r_eff (R* = r_i r_j / (r_i + r_j), or r for a wall) is not used by the linear spring.
  static PairConstants pair_constants(const Params& p, double m_eff, double /*r_eff*/) {
    if (p.damping_per_mass > 0.0) return {p.damping_per_mass * m_eff};
    return {2.0 * p.zeta * std::sqrt(p.kn * m_eff)};
  }

  // Collision time of the undamped spring for an effective mass: pi / omega_0.
  static double contact_time(const Params& p, double m_eff, double /*r_eff*/) { return pi / std::sqrt(p.kn / m_eff); }

  // Whether a contact can slide (a Coulomb cap above zero): frictionless contacts are not
  // counted as sliding in the observables.
  static bool can_slide(const Params& p) { return p.mu > 0; }

  // The elastic (conservative) part of the normal force; fn minus it is dissipative.
  static double elastic_normal_force(const Params& p, const PairConstants&, double delta) { return p.kn * delta; }

  template <int D>
  static double tangential_energy(const Params& p, const History<D>& h) {
    double s2 = h.s[0] * h.s[0];
    for (int c = 1; c < D; ++c) s2 += h.s[c] * h.s[c];
    return 0.5 * p.kt * s2;
  }
  // The change of the tangential energy from old to next (the energy budget's sliding term).
  template <int D>
  static double tangential_energy_change(const Params& p, const History<D>& next, const History<D>& old) {
    double a = next.s[0] * next.s[0], b = old.s[0] * old.s[0];
    for (int c = 1; c < D; ++c) {
      a += next.s[c] * next.s[c];
      b += old.s[c] * old.s[c];
    }
    return 0.5 * p.kt * (a - b);
  }
  template <int D>
  static double stored_energy(const Params& p, const PairConstants&, double delta, const History<D>& h) {
    double s2 = h.s[0] * h.s[0];
    for (int c = 1; c < D; ++c) s2 += h.s[c] * h.s[c];
    return 0.5 * p.kn * delta * delta + 0.5 * p.kt * s2;
  }

  template <int D, class T = double>
  __attribute__((always_inline)) static ContactForce<D, T> evaluate(const Params& p, const PairConstantsT<T>& pc,
                                                                    const ContactGeometry<D, T>& g,
                                                                    const History<D, T>& old, History<D, T>& next,
                                                                    double dt) {
    ContactForce<D, T> o;
    const T vn = normal_velocity(g);
    const T fn_raw = p.kn * g.delta - pc.gamma_n * vn;  // delta grows at -vn
    o.fn = lanes::select(fn_raw > 0.0, fn_raw, lanes::splat<T>(0.0));
    tangential_spring<D, T>(g, vn, old.s, p.kt, p.gamma_t, p.mu, dt, o, next.s);
    return o;
  }
};

}  // namespace grainflow
