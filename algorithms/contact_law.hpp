// Linear spring-dashpot (Kelvin-Voigt) normal force with a Cundall-Strack tangential spring
// and a Coulomb cap. One pure function shared by grain-grain and grain-wall contacts.
#pragma once

#include <cmath>

#include "engine/vec.hpp"

namespace grainflow {

struct ContactParams {
  double kn = 1000.0;    // normal stiffness
  double kt = 750.0;     // tangential stiffness
  double zeta = 1.0;     // normal damping ratio: gamma_n = 2 zeta sqrt(kn m_eff); 1 = critical
  double gamma_t = 0.0;  // tangential viscous damping coefficient (force per velocity)
  double mu = 0.5;       // Coulomb friction coefficient
};

template <int D>
struct ContactOut {
  Vec<D> force;   // force on side i (the lower id, or the grain for a wall contact)
  Vec<D> ft;      // tangential part of force
  Vec<D> spring;  // tangential spring elongation after this step
  double fn;      // normal force magnitude (>= 0)
  bool sliding;   // Coulomb cap active
};

// gamma_n = 2 zeta sqrt(kn m_eff): the normal damping coefficient of this pair (callers cache it).
inline double normal_damping(const ContactParams& p, double m_eff) { return 2.0 * p.zeta * std::sqrt(p.kn * m_eff); }

// n: unit normal pointing from j (or the wall) to i; delta > 0: overlap;
// v_rel: velocity of i's contact point relative to j's; spring_old: elongation carried from
// the previous step (any orientation; projected onto the current tangent plane here).
template <int D>
inline ContactOut<D> evaluate_contact(const ContactParams& p, double gamma_n, const Vec<D>& n,
                                      double delta, const Vec<D>& v_rel,
                                      const Vec<D>& spring_old, double dt) {
  ContactOut<D> out;
  const double vn = v_rel.dot(n);
  const double delta_dot = -vn;
  const double fn_raw = p.kn * delta + gamma_n * delta_dot;
  out.fn = fn_raw > 0.0 ? fn_raw : 0.0;

  const Vec<D> vt = v_rel - vn * n;
  Vec<D> s = spring_old - spring_old.dot(n) * n;  // rotate history into the tangent plane
  s += vt * dt;
  Vec<D> ft = -p.kt * s - p.gamma_t * vt;
  const double cap = p.mu * out.fn;
  const double ft2 = ft.squaredNorm();
  out.sliding = ft2 > cap * cap;
  if (out.sliding) {
    ft *= cap / std::sqrt(ft2);
    // Rescale the spring so that it carries the capped force (Cundall-Strack on slip).
    s = p.kt > 0.0 ? Vec<D>((-ft - p.gamma_t * vt) / p.kt) : Vec<D>(Vec<D>::Zero());
  }
  out.spring = s;
  out.ft = ft;
  out.force = out.fn * n + ft;
  return out;
}

// Collision time of the undamped linear spring for an effective mass: pi / omega_0.
inline double collision_time(double kn, double m_eff) { return 3.14159265358979323846 / std::sqrt(kn / m_eff); }

}  // namespace grainflow
