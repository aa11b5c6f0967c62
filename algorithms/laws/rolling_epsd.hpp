// Rolling resistance as an elastic-plastic spring-dashpot (EPSD; Iwashita & Oda, J. Eng. Mech.
// 124 (1998); Ai, Chen, Rotter & Ooi, Powder Technol. 206 (2011), model C) added to the linear
// spring-dashpot. The couple on side i (side j receives its opposite) is a spring on the
// relative rotation plus a dashpot:
//   M_k <- M_k - k_r w_rel dt, capped at |M_k| <= M_max = mu_r R* F_n (the plastic limit),
//   M_d  = -C_r w_rel while |M_k| < M_max, 0 at the cap,
// with k_r = 2.25 k_n mu_r^2 R*^2 (Ai et al. eq. 15) and C_r = eta_r 2 sqrt(I* k_r), I* =
// 0.4 m* R*^2 (the CDT law's reduced moment; Ai et al. use the pair's rolling moment of
// inertia, which this interface does not see). The spring torque M_k is the contact's own
// history (besides the tangential spring): a resting contact holds a couple up to M_max with
// no rotation, so a grain on a slope or a pile stands still without chatter. While the contact
// rolls the spring sits at the cap, so a rolling disk decelerates as with the CDT law and stops
// after s = 3 v0^2 / (4 mu_r g) (sphere: 7 v0^2 / (10 mu_r g)) plus the spring's short elastic
// phases. In 3D the twisting part of w_rel (along the normal) is left out. The energy budget
// books the couple's work less the spring's energy change as rolling dissipation.
#pragma once

#include <cmath>

#include "algorithms/laws/linear_spring.hpp"

namespace grainflow {

struct LinearEpsd {
  static constexpr const char* name = "linear-epsd";
  static constexpr bool rolling = true;
  using Params = ContactParams;
  using Base = LinearSpringDashpot;
  template <int D>
  struct History {
    double s[D];            // the tangential spring (as the linear law's, first)
    double m[rot_dofs<D>];  // the rolling spring's couple M_k on side i
  };
  struct PairConstants {
    double gamma_n;  // as the linear law
    double r_eff;    // R*: the rolling lever
    double k_r;      // rolling stiffness 2.25 k_n mu_r^2 R*^2
    double c_r;      // rolling damping eta_r 2 sqrt(I* k_r)
  };

  static void prepare(Params&) {}
  static PairConstants pair_constants(const Params& p, double m_eff, double r_eff) {
    const double k_r = 2.25 * p.kn * p.rolling_friction * p.rolling_friction * r_eff * r_eff;
    const double i_eff = 0.4 * m_eff * r_eff * r_eff;
    return {Base::pair_constants(p, m_eff, r_eff).gamma_n, r_eff, k_r,
            p.rolling_damping * 2.0 * std::sqrt(i_eff * k_r)};
  }
  static double contact_time(const Params& p, double m_eff, double r_eff) {
    return Base::contact_time(p, m_eff, r_eff);
  }
  static bool can_slide(const Params& p) { return p.mu > 0; }
  static double elastic_normal_force(const Params& p, const PairConstants& c, double delta) {
    return Base::elastic_normal_force(p, {c.gamma_n}, delta);
  }
  template <int D>
  static Base::History<D> base(const History<D>& h) {
    Base::History<D> b;
    for (int c = 0; c < D; ++c) b.s[c] = h.s[c];
    return b;
  }
  template <int D>
  static double tangential_energy(const Params& p, const History<D>& h) {
    return Base::tangential_energy(p, base(h));
  }
  template <int D>
  static double tangential_energy_change(const Params& p, const History<D>& next, const History<D>& old) {
    return Base::tangential_energy_change(p, base(next), base(old));
  }
  // The rolling spring's energy |M_k|^2 / (2 k_r).
  template <int D>
  static double rolling_energy(const Params&, const PairConstants& c, const History<D>& h) {
    if (!(c.k_r > 0.0)) return 0.0;
    double m2 = h.m[0] * h.m[0];
    for (int k = 1; k < rot_dofs<D>; ++k) m2 += h.m[k] * h.m[k];
    return 0.5 * m2 / c.k_r;
  }
  template <int D>
  static double stored_energy(const Params& p, const PairConstants& c, double delta, const History<D>& h) {
    return Base::stored_energy(p, {c.gamma_n}, delta, base(h)) + rolling_energy<D>(p, c, h);
  }

  template <int D>
  __attribute__((always_inline)) static ContactForce<D> evaluate(const Params& p, const PairConstants& pc,
                                                                 const ContactGeometry<D>& g, const History<D>& old,
                                                                 History<D>& next, double dt) {
    Base::History<D> bn;
    ContactForce<D> o = Base::evaluate(p, {pc.gamma_n}, g, base(old), bn, dt);
    for (int c = 0; c < D; ++c) next.s[c] = bn.s[c];
    constexpr int RD = rot_dofs<D>;
    double wr[RD];
    for (int c = 0; c < RD; ++c) wr[c] = g.w_rel[c];
    if constexpr (D == 3) {  // rolling only: the twist about the normal is not resisted
      const double wn = wr[0] * g.n[0] + wr[1] * g.n[1] + wr[2] * g.n[2];
      for (int c = 0; c < 3; ++c) wr[c] -= wn * g.n[c];
    }
    const double cap = p.rolling_friction * pc.r_eff * o.fn;
    double m2 = 0.0;
    for (int c = 0; c < RD; ++c) {
      next.m[c] = old.m[c] - pc.k_r * wr[c] * dt;
      m2 += next.m[c] * next.m[c];
    }
    const double mk = std::sqrt(m2);
    const bool plastic = mk > cap;
    if (plastic) {
      const double scale = mk > 0.0 ? cap / mk : 0.0;
      for (int c = 0; c < RD; ++c) next.m[c] *= scale;
    }
    for (int c = 0; c < RD; ++c) o.tr[c] = next.m[c] - (plastic ? 0.0 : pc.c_r * wr[c]);
    return o;
  }
};

}  // namespace grainflow
