// Analytic results for the tests: restitution and duration of the force-clamped linear
// spring-dashpot (Schwager & Poschel, Granular Matter 9 (2007) 465; ../shared/reference/physics.md).
#pragma once

#include <cmath>

namespace grainflow::analytic {

// zeta = gamma_n / (2 sqrt(k_n m_eff)), omega0 = sqrt(k_n / m_eff).
inline double restitution_clamped(double zeta) {
  const double w0 = 1.0, beta = zeta * w0;
  if (zeta == 1.0) return std::exp(-2.0);
  if (beta < w0 / std::sqrt(2.0)) {
    const double w = std::sqrt(w0 * w0 - beta * beta);
    return std::exp(-(beta / w) * (M_PI - std::atan(2 * beta * w / (w * w - beta * beta))));
  }
  if (beta < w0) {
    const double w = std::sqrt(w0 * w0 - beta * beta);
    return std::exp(-(beta / w) * std::atan(2 * beta * w / (beta * beta - w * w)));
  }
  const double om = std::sqrt(beta * beta - w0 * w0);
  return std::exp(-(beta / om) * std::log((beta + om) / (beta - om)));
}

// Time from first touch until the clamped force k x + gamma x' returns to zero, in units of
// 1/omega0, for zeta <= 1: tan(w t) = -2 beta w / (w^2 - beta^2).
inline double duration_clamped(double zeta) {
  const double w0 = 1.0, beta = zeta * w0;
  if (zeta >= 1.0) return 2.0;  // critical damping: 2 / omega0
  const double w = std::sqrt(w0 * w0 - beta * beta);
  return (M_PI - std::atan2(2 * beta * w, w * w - beta * beta)) / w;
}

}  // namespace grainflow::analytic
