// The vocabulary every contact law speaks: the geometry of one contact in D dimensions, what a
// law returns for it, and the lever-arm torques. A law is a small value type (the pattern of
// HOOMD-blue's EvaluatorPair*):
//
//   struct Law {
//     static constexpr const char* name;                 // registry name (material.law)
//     struct Params;                                     // the law's parameters
//     template <int D> struct History;                   // per-contact memory, POD of doubles
//     struct PairConstants;                              // per-pair constants, cached at rebuild
//     static void prepare(Params&);                       // derive what the law needs, once
//     static PairConstants pair_constants(const Params&, double m_eff, double r_eff);
//     template <int D> static ContactForce<D> evaluate(const Params&, const PairConstants&,
//         const ContactGeometry<D>&, const History<D>& old, History<D>& next, double dt);
//     static double contact_time(const Params&, double m_eff, double r_eff);  // the time step
//     static bool can_slide(const Params&);                            // observables
//     static double elastic_normal_force(const Params&, const PairConstants&, double delta);
//     template <int D> static double tangential_energy(const Params&, const History<D>&);
//     template <int D> static double stored_energy(const Params&, const PairConstants&, double delta,
//                                                  const History<D>&);
//   };
//
// Optional: a law written in the lanes vocabulary (engine/core/lanes.hpp) for any T, with
// `template <int D, class T = double> struct History`, `template <class T = double> struct
// PairConstantsT` (PairConstants = PairConstantsT<>), evaluate templated on T and
// `static constexpr bool packed = true`, gets the packed AVX2 pair kernel (four contacts per
// register, the same bits; see law_packs below and linear_spring.hpp, hertz_mindlin.hpp).
//
// The engine's pair and wall loops are templates over the law; nothing outside the law knows
// its form. Side i is the lower id of a pair, or the grain of a wall contact (side j = wall).
#pragma once

#include <cmath>
#include <cstddef>

#include "engine/core/lanes.hpp"
#include "engine/core/vec.hpp"

namespace grainflow {

// Rotation of the pair in the form the tangential velocity needs: 2D, w_i r_i + w_j r_j (about
// z); 3D, the vector r_i w_i + r_j w_j. T: double, or lanes::Pack4 (four contacts at once, the
// packed pair kernel; engine/core/lanes.hpp).
template <int D, class T = double>
struct ContactSpin;
template <class T>
struct ContactSpin<2, T> {
  T s;
};
template <class T>
struct ContactSpin<3, T> {
  T s[3];
};

template <int D, class T = double>
struct ContactGeometry {
  T n[D];   // unit normal pointing from j to i
  T delta;  // overlap (> 0 in contact)
  T dv[D];  // v_i - v_j
  ContactSpin<D, T> spin;
  T w_rel[rot_dofs<D>];  // w_i - w_j (w_i for a wall); set only for laws that roll
};

template <int D, class T = double>
struct ContactForce {
  T f[D];                  // force on side i (side j receives -f)
  T ft[D];                 // its tangential part
  T fn;                    // normal force magnitude (>= 0)
  lanes::Mask<T> sliding;  // Coulomb cap active
  T tr[rot_dofs<D>];       // a law that rolls: its couple on side i (j receives -tr)
};

// A law whose evaluate is written in the lanes vocabulary for any T (`static constexpr bool
// packed = true`) gets the packed pair kernel on AVX2 in D dimensions from
// `packed_from_dimension` on (default 2); the others always run one contact at once.
template <class Law, int D>
constexpr bool law_packs_() {
  if constexpr (requires { Law::packed; }) {
    if constexpr (requires { Law::packed_from_dimension; })
      return Law::packed && D >= Law::packed_from_dimension;
    else
      return Law::packed;
  } else {
    return false;
  }
}
template <class Law, int D>
inline constexpr bool law_packs = law_packs_<Law, D>();

// A law with `static constexpr bool rolling = true` returns a rolling couple in
// ContactForce::tr and reads ContactGeometry::w_rel; for the others the kernels skip both.
template <class Law>
constexpr bool law_rolls_() {
  if constexpr (requires { Law::rolling; })
    return Law::rolling;
  else
    return false;
}
template <class Law>
inline constexpr bool law_rolls = law_rolls_<Law>();

// The energy a rolling law's own spring holds (Law::rolling_energy; 0 for a law without one,
// such as the constant directional torque): the energy budget books the rest of its couple's
// work as dissipated.
template <class Law, int D>
inline double law_rolling_energy(const typename Law::Params& p, const typename Law::PairConstants& pc,
                                 const typename Law::template History<D>& h) {
  if constexpr (requires { Law::template rolling_energy<D>(p, pc, h); })
    return Law::template rolling_energy<D>(p, pc, h);
  else
    return 0.0;
}

// Normal component of the relative velocity, v_rel . n (the overlap grows at -vn).
template <int D, class T>
__attribute__((always_inline)) inline T normal_velocity(const ContactGeometry<D, T>& g) {
  T vn = g.dv[0] * g.n[0];
  for (int c = 1; c < D; ++c) vn += g.dv[c] * g.n[c];
  return vn;
}

// Tangential velocity of i's contact point relative to j's: dv - (r_i w_i + r_j w_j) x n minus
// its normal part (rotation has no normal component). In 2D, dv + spin (n_y, -n_x) - vn n.
template <int D, class T>
__attribute__((always_inline)) inline void tangential_velocity(const ContactGeometry<D, T>& g, T vn, T vt[D]) {
  if constexpr (D == 2) {
    vt[0] = g.dv[0] + g.spin.s * g.n[1] - vn * g.n[0];
    vt[1] = g.dv[1] - g.spin.s * g.n[0] - vn * g.n[1];
  } else {
    const T* s = g.spin.s;
    const T* n = g.n;
    vt[0] = g.dv[0] - (s[1] * n[2] - s[2] * n[1]) - vn * n[0];
    vt[1] = g.dv[1] - (s[2] * n[0] - s[0] * n[2]) - vn * n[1];
    vt[2] = g.dv[2] - (s[0] * n[1] - s[1] * n[0]) - vn * n[2];
  }
}

// n x f_t, the torque per unit lever arm: side i (arm r_i) gets -(r_i c), side j -(r_j c).
// 2D: the z component (a scalar); 3D: the vector.
template <int D, class T = double>
struct TorqueFactor;
template <class T>
struct TorqueFactor<2, T> {
  T t;
};
template <class T>
struct TorqueFactor<3, T> {
  T t[3];
};

template <int D, class T>
__attribute__((always_inline)) inline TorqueFactor<D, T> torque_factor(const T n[D], const T ft[D]) {
  TorqueFactor<D, T> o;
  if constexpr (D == 2) {
    o.t = n[0] * ft[1] - n[1] * ft[0];
  } else {
    o.t[0] = n[1] * ft[2] - n[2] * ft[1];
    o.t[1] = n[2] * ft[0] - n[0] * ft[2];
    o.t[2] = n[0] * ft[1] - n[1] * ft[0];
  }
  return o;
}

// The tangential history x_old (an elongation or a spring force) turned into the current
// tangent plane: the projection, in 3D rescaled to the old length, so that the spring turns
// with the contact frame (a rigidly rotating pair keeps its spring; LAMMPS pair granular,
// LIGGGHTS do the same). 2D keeps the plain projection: it loses (omega dt)^2 / 2 of the spring
// per step of a rotating pair, and changing it would change every 2D bit.
template <int D, class T>
__attribute__((always_inline)) inline void turn_into_tangent_plane(const T x_old[D], const T n[D], T x[D]) {
  T xn = x_old[0] * n[0];
  for (int c = 1; c < D; ++c) xn += x_old[c] * n[c];
  for (int c = 0; c < D; ++c) x[c] = x_old[c] - xn * n[c];
  if constexpr (D == 3) {
    const T old2 = x_old[0] * x_old[0] + x_old[1] * x_old[1] + x_old[2] * x_old[2];
    const T new2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
    if constexpr (lanes::is_scalar<T>) {
      if (new2 > 0.0 && old2 > new2) {
        const double k = std::sqrt(old2 / new2);
        for (int c = 0; c < 3; ++c) x[c] *= k;
      }
    } else {
      const lanes::Mask<T> turn = (new2 > 0.0) & (old2 > new2);
      if (lanes::any(turn)) {
        const T k = lanes::sqrt(old2 / new2);
        for (int c = 0; c < 3; ++c) x[c] = lanes::select(turn, x[c] * k, x[c]);
      }
    }
  }
}

// The Coulomb cap |F_t| <= cap: true (sliding) with ft scaled onto the cap.
template <int D, class T>
__attribute__((always_inline)) inline lanes::Mask<T> coulomb_cap(T ft[D], T cap) {
  T ft2 = ft[0] * ft[0];
  for (int c = 1; c < D; ++c) ft2 += ft[c] * ft[c];
  const lanes::Mask<T> sliding = ft2 > cap * cap;
  if constexpr (lanes::is_scalar<T>) {
    if (sliding) {
      const double scale = cap / std::sqrt(ft2);
      for (int c = 0; c < D; ++c) ft[c] *= scale;
    }
  } else if (lanes::any(sliding)) {
    const T scale = cap / lanes::sqrt(ft2);
    for (int c = 0; c < D; ++c) ft[c] = lanes::select(sliding, ft[c] * scale, ft[c]);
  }
  return sliding;
}

template <int D, class T>
__attribute__((always_inline)) inline void finish_tangential(const ContactGeometry<D, T>& g, const T ft[D],
                                                             ContactForce<D, T>& o) {
  for (int c = 0; c < D; ++c) {
    o.ft[c] = ft[c];
    o.f[c] = o.fn * g.n[c] + ft[c];
  }
}

// The Cundall-Strack tangential spring with viscous damping and the Coulomb cap (the linear
// laws): the old elongation s_old turned into the current tangent plane and grown by v_t dt,
// F_t = -kt s - gt v_t, capped at mu F_n with the spring rescaled to carry the capped force.
// Fills o.ft, o.f (= fn n + F_t; o.fn is read) and o.sliding, and the new elongation s_next.
template <int D, class T>
__attribute__((always_inline)) inline void tangential_spring(const ContactGeometry<D, T>& g, T vn, const T s_old[D],
                                                             double kt, double gt, double mu, double dt,
                                                             ContactForce<D, T>& o, T s_next[D]) {
  T vt[D];
  tangential_velocity(g, vn, vt);
  T s[D], ft[D];
  turn_into_tangent_plane<D, T>(s_old, g.n, s);
  for (int c = 0; c < D; ++c) s[c] += vt[c] * dt;
  for (int c = 0; c < D; ++c) ft[c] = -kt * s[c] - gt * vt[c];
  o.sliding = coulomb_cap<D, T>(ft, mu * o.fn);
  // On slip the spring is rescaled so that it carries the capped force (Cundall-Strack).
  if constexpr (lanes::is_scalar<T>) {
    if (o.sliding)
      for (int c = 0; c < D; ++c) s[c] = kt > 0.0 ? (-ft[c] - gt * vt[c]) / kt : 0.0;
  } else if (lanes::any(o.sliding)) {
    for (int c = 0; c < D; ++c)
      s[c] = lanes::select(o.sliding, kt > 0.0 ? (-ft[c] - gt * vt[c]) / kt : lanes::splat<T>(0.0), s[c]);
  }
  for (int c = 0; c < D; ++c) s_next[c] = s[c];
  finish_tangential<D, T>(g, ft, o);
}

// The same spring kept as its elastic force e = kt s (a stiffness that changes with the
// contact, Mindlin's): e_old turned into the tangent plane, times keep (<= 1: the share of the
// old force the contact keeps), plus kt v_t dt; F_t = -e - gt v_t, capped at mu F_n with e
// set to carry the capped force. No division.
template <int D, class T>
__attribute__((always_inline)) inline void tangential_spring_force(const ContactGeometry<D, T>& g, T vn,
                                                                   const T e_old[D], T keep, T kt, T gt, double mu,
                                                                   double dt, ContactForce<D, T>& o, T e_next[D]) {
  T vt[D];
  tangential_velocity(g, vn, vt);
  T e[D], ft[D];
  turn_into_tangent_plane<D, T>(e_old, g.n, e);
  for (int c = 0; c < D; ++c) e[c] = e[c] * keep + kt * vt[c] * dt;
  for (int c = 0; c < D; ++c) ft[c] = -e[c] - gt * vt[c];
  o.sliding = coulomb_cap<D, T>(ft, mu * o.fn);
  if constexpr (lanes::is_scalar<T>) {
    if (o.sliding)
      for (int c = 0; c < D; ++c) e[c] = -ft[c] - gt * vt[c];
  } else if (lanes::any(o.sliding)) {
    for (int c = 0; c < D; ++c) e[c] = lanes::select(o.sliding, -ft[c] - gt * vt[c], e[c]);
  }
  for (int c = 0; c < D; ++c) e_next[c] = e[c];
  finish_tangential<D, T>(g, ft, o);
}

}  // namespace grainflow
