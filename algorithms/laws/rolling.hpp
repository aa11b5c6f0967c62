// Rolling resistance added to the linear spring-dashpot: the constant directional torque model
// (CDT; Zhou et al., Physica A 269 (1999); Ai, Chen, Rotter & Ooi, Powder Technol. 206 (2011),
// model A): a couple M_r = -mu_r R* F_n w_rel / |w_rel| on side i (side j receives -M_r), with
// w_rel = w_i - w_j. Regularised so that a resting contact stays at rest instead of chattering:
// the couple never exceeds what stops the relative rotation within the step,
// |M_r| <= I* |w_rel| / dt with I* = 0.4 m* R*^2, below the reduced moment of inertia of any
// pair of disks or spheres (and of a grain on a wall), so it cannot reverse the rotation.
// A disk rolling on a flat floor at v0 stops after s = 3 v0^2 / (4 mu_r g) (sphere:
// 7 v0^2 / (10 mu_r g)). The energy budget books the couple's work as rolling dissipation.
#pragma once

#include <cmath>

#include "algorithms/laws/linear_spring.hpp"

namespace grainflow {

struct LinearRolling {
  static constexpr const char* name = "linear-rolling";
  static constexpr bool rolling = true;
  using Params = ContactParams;
  using Base = LinearSpringDashpot;
  template <int D>
  using History = Base::History<D>;
  struct PairConstants {
    double gamma_n;  // as the linear law
    double r_eff;    // R*: the rolling lever
    double i_eff;    // 0.4 m* R*^2: the regularisation's moment
  };

  static void prepare(Params&) {}
  static PairConstants pair_constants(const Params& p, double m_eff, double r_eff) {
    return {Base::pair_constants(p, m_eff, r_eff).gamma_n, r_eff, 0.4 * m_eff * r_eff * r_eff};
  }
  static double contact_time(const Params& p, double m_eff, double r_eff) {
    return Base::contact_time(p, m_eff, r_eff);
  }
  static bool can_slide(const Params& p) { return p.mu > 0; }
  static double elastic_normal_force(const Params& p, const PairConstants& c, double delta) {
    return Base::elastic_normal_force(p, {c.gamma_n}, delta);
  }
  template <int D>
  static double tangential_energy(const Params& p, const History<D>& h) {
    return Base::tangential_energy(p, h);
  }
  template <int D>
  static double tangential_energy_change(const Params& p, const History<D>& next, const History<D>& old) {
    return Base::tangential_energy_change(p, next, old);
  }
  template <int D>
  static double stored_energy(const Params& p, const PairConstants& c, double delta, const History<D>& h) {
    return Base::stored_energy(p, {c.gamma_n}, delta, h);
  }

  template <int D>
  __attribute__((always_inline)) static ContactForce<D> evaluate(const Params& p, const PairConstants& pc,
                                                                 const ContactGeometry<D>& g, const History<D>& old,
                                                                 History<D>& next, double dt) {
    ContactForce<D> o = Base::evaluate(p, {pc.gamma_n}, g, old, next, dt);
    constexpr int RD = rot_dofs<D>;
    double w2 = g.w_rel[0] * g.w_rel[0];
    for (int c = 1; c < RD; ++c) w2 += g.w_rel[c] * g.w_rel[c];
    const double wn = std::sqrt(w2);
    const double cap = p.rolling_friction * pc.r_eff * o.fn;
    const double stop = pc.i_eff * wn / dt;
    const double m = cap < stop ? cap : stop;
    for (int c = 0; c < RD; ++c) o.tr[c] = wn > 0.0 ? -m * g.w_rel[c] / wn : 0.0;
    return o;
  }
};

}  // namespace grainflow
