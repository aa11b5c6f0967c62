// Time integrators, split into predict and correct as in the paper's flowchart: Gear
// predictor-corrector (six values, fifth order) and velocity Verlet. Here are the per-component
// steps and the flat-array predictors; the loops over particles are the engine's kernels.
#pragma once

#include <array>
#include <cstddef>
#include <utility>

namespace grainflow {

enum class IntegratorKind { gear, verlet };

struct IntegratorInfo {
  const char* name;
  IntegratorKind kind;
  int derivatives;             // time derivatives of x stored beyond v (Gear: 4, d2..d5; Verlet: 1)
  double default_dt_fraction;  // dt = fraction * t_c when simulation.dt is not given
};

// Gear's default step: t_c/200, because at coarser steps Gear gains energy in critically damped
// dense beds (measured, README "Time step"); Verlet: t_c/10, the paper's.
inline constexpr std::array<IntegratorInfo, 2> integrators{{
    {"gear", IntegratorKind::gear, 4, 0.005},
    {"verlet", IntegratorKind::verlet, 1, 0.1},
}};

inline const IntegratorInfo& integrator_info(IntegratorKind k) {
  return integrators[k == IntegratorKind::gear ? 0 : 1];
}
inline const char* to_string(IntegratorKind k) { return integrator_info(k).name; }

// Gear corrector coefficients for a second-order ODE, six values. Allen & Tildesley, Computer
// Simulation of Liquids (1987), appendix E / Fiche F.2; c0 = 3/16 instead of 3/20 because the
// forces depend on velocity (damping), as recommended there and in Poschel & Schwager (2005).
struct GearCoefficients {
  static constexpr double c0 = 3.0 / 16.0, c1 = 251.0 / 360.0, c2 = 1.0, c3 = 11.0 / 18.0, c4 = 1.0 / 6.0,
                          c5 = 1.0 / 60.0;
};

// Derivatives are stored unscaled (x, v, a, da/dt, ...), so the corrector factors below are
// c_k * k! / (2 dt^(k-2)).
struct GearFactors {
  double dt, h2, h3, h4, h5;  // dt^k / k!
  double k0, k1, k3, k4, k5;  // corrector multipliers of delta-a
  explicit GearFactors(double step) : dt(step) {
    using C = GearCoefficients;
    h2 = dt * dt / 2.0;
    h3 = h2 * dt / 3.0;
    h4 = h3 * dt / 4.0;
    h5 = h4 * dt / 5.0;
    k0 = C::c0 * h2;
    k1 = C::c1 * dt / 2.0;
    k3 = C::c3 * 3.0 / dt;
    k4 = C::c4 * 12.0 / (dt * dt);
    k5 = C::c5 * 60.0 / (dt * dt * dt);
  }
};

template <class T>
inline void gear_predict_one(T& x, T& v, T& a, T& b, T& c, T& e, const GearFactors& g) {
  const double dt = g.dt;
  x += v * dt + a * g.h2 + b * g.h3 + c * g.h4 + e * g.h5;
  v += a * dt + b * g.h2 + c * g.h3 + e * g.h4;
  a += b * dt + c * g.h2 + e * g.h3;
  b += c * dt + e * g.h2;
  c += e * dt;
}

template <class T>
__attribute__((always_inline)) inline void gear_correct_one(T& x, T& v, T& a, T& b, T& c, T& e, const T& a_new,
                                                            const GearFactors& g) {
  const T da = a_new - a;
  x += da * g.k0;
  v += da * g.k1;
  a = a_new;
  b += da * g.k3;
  c += da * g.k4;
  e += da * g.k5;
}

// Velocity Verlet's corrector (the second half kick) of one component.
template <class T>
__attribute__((always_inline)) inline void verlet_correct_one(T& v, T& a, const T& a_new, double half_dt) {
  a = a_new;
  v += a * half_dt;
}

// Gear's predictor over m independent components (x, v and four derivatives, each a flat
// array). Local restrict pointers: the loop keeps everything in registers and vectorises.
__attribute__((always_inline)) inline void gear_predict_flat(double* __restrict x, double* __restrict v,
                                                             double* __restrict a, double* __restrict b,
                                                             double* __restrict c, const double* __restrict e,
                                                             std::size_t m, const GearFactors& g) {
  const double dt = g.dt, h2 = g.h2, h3 = g.h3, h4 = g.h4, h5 = g.h5;
  for (std::size_t k = 0; k < m; ++k) {
    x[k] += v[k] * dt + a[k] * h2 + b[k] * h3 + c[k] * h4 + e[k] * h5;
    v[k] += a[k] * dt + b[k] * h2 + c[k] * h3 + e[k] * h4;
    a[k] += b[k] * dt + c[k] * h2 + e[k] * h3;
    b[k] += c[k] * dt + e[k] * h2;
    c[k] += e[k] * dt;
  }
}

// Velocity Verlet's kick-drift over m components; forces then see the half-step velocity (as
// LAMMPS does).
__attribute__((always_inline)) inline void verlet_predict_flat(double* __restrict x, double* __restrict v,
                                                               const double* __restrict a, std::size_t m, double dt) {
  const double h = 0.5 * dt;
  for (std::size_t k = 0; k < m; ++k) {
    v[k] += a[k] * h;
    x[k] += v[k] * dt;
  }
}

}  // namespace grainflow
