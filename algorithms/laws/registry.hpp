// The registry of contact laws: one row per law (its name, its parameter table with the
// validation of each key, and the dispatch from the run-time choice to the law's type). Adding
// a law: its file in algorithms/laws/, one enumerator, one row in `laws`, one case in with_law.
#pragma once

#include <algorithm>
#include <array>
#include <string_view>

#include "algorithms/laws/hertz_mindlin.hpp"
#include "algorithms/laws/linear_spring.hpp"
#include "algorithms/laws/rolling.hpp"
#include "algorithms/laws/rolling_epsd.hpp"

namespace grainflow {

enum class LawKind { linear, hertz, linear_rolling, linear_epsd };

// One parameter of a law: the TOML key (in [material] and [walls]), the field, its constraint
// and the text of its meaning (for `grainflow config --defaults` and the README).
struct LawParam {
  enum class Check { positive, non_negative, unit_interval, below_half };  // (0, 1], [0, 0.5)
  const char* key;
  double ContactParams::*field;
  Check check;
  const char* meaning;
};

struct LawInfo {
  const char* name;
  LawKind kind;
  const LawParam* params;
  std::size_t param_count;
  const char* summary;
};

inline constexpr LawParam linear_params[] = {
    {"kn", &ContactParams::kn, LawParam::Check::positive, "normal stiffness (force per length)"},
    {"kt", &ContactParams::kt, LawParam::Check::non_negative, "tangential stiffness (force per length)"},
    {"damping", &ContactParams::zeta, LawParam::Check::non_negative,
     "normal damping ratio zeta: gamma_n = 2 zeta sqrt(kn m_eff); 1 = critical"},
    {"damping_per_mass", &ContactParams::damping_per_mass, LawParam::Check::non_negative,
     "normal damping per unit effective mass (LAMMPS gran/hooke's gamma_n): when > 0, gamma_n = damping_per_mass "
     "m_eff replaces damping"},
    {"tangential_damping", &ContactParams::gamma_t, LawParam::Check::non_negative,
     "tangential viscous damping (force per velocity)"},
    {"friction", &ContactParams::mu, LawParam::Check::non_negative, "Coulomb friction coefficient mu"},
};

inline constexpr LawParam hertz_params[] = {
    {"youngs_modulus", &ContactParams::youngs_modulus, LawParam::Check::positive, "Young's modulus E"},
    {"poisson", &ContactParams::poisson, LawParam::Check::below_half, "Poisson ratio nu, in [0, 0.5)"},
    {"restitution", &ContactParams::restitution, LawParam::Check::unit_interval,
     "coefficient of restitution e of a head-on impact, in (0, 1]"},
    {"impact_speed", &ContactParams::impact_speed, LawParam::Check::positive,
     "largest expected impact speed: the time step is dt_fraction of the Hertz contact time at it"},
    {"friction", &ContactParams::mu, LawParam::Check::non_negative, "Coulomb friction coefficient mu"},
};

// The linear law's parameters and mu_r.
template <std::size_t N, std::size_t M>
constexpr std::array<LawParam, N + M> join(const LawParam (&a)[N], const LawParam (&b)[M]) {
  std::array<LawParam, N + M> out{};
  for (std::size_t k = 0; k < N; ++k) out[k] = a[k];
  for (std::size_t k = 0; k < M; ++k) out[N + k] = b[k];
  return out;
}
inline constexpr LawParam rolling_param[] = {
    {"rolling_friction", &ContactParams::rolling_friction, LawParam::Check::non_negative,
     "rolling resistance mu_r: a couple of at most mu_r R* F_n against the relative rotation"},
};
inline constexpr auto linear_rolling_params = join(linear_params, rolling_param);
inline constexpr LawParam epsd_params_own[] = {
    {"rolling_friction", &ContactParams::rolling_friction, LawParam::Check::non_negative,
     "rolling resistance mu_r: the rolling spring's couple is capped at mu_r R* F_n"},
    {"rolling_damping", &ContactParams::rolling_damping, LawParam::Check::non_negative,
     "EPSD rolling damping ratio eta_r: C_r = eta_r 2 sqrt(0.4 m* R*^2 k_r), k_r = 2.25 kn mu_r^2 R*^2"},
};
inline constexpr auto linear_epsd_params = join(linear_params, epsd_params_own);

inline constexpr std::array<LawInfo, 4> laws{{
    {LinearSpringDashpot::name, LawKind::linear, linear_params, std::size(linear_params),
     "linear spring-dashpot normal force, Cundall-Strack tangential spring, Coulomb cap (the paper)"},
    {HertzMindlin::name, LawKind::hertz, hertz_params, std::size(hertz_params),
     "Hertz normal force, Mindlin tangential stiffness, damping for a speed-independent restitution, Coulomb cap"},
    {LinearRolling::name, LawKind::linear_rolling, linear_rolling_params.data(), linear_rolling_params.size(),
     "the linear law with a constant directional rolling-resistance couple (CDT), regularised at rest"},
    {LinearEpsd::name, LawKind::linear_epsd, linear_epsd_params.data(), linear_epsd_params.size(),
     "the linear law with an elastic-plastic spring-dashpot rolling couple (EPSD, its own history)"},
}};

inline const LawInfo& law_info(LawKind k) {
  for (const auto& l : laws)
    if (l.kind == k) return l;
  return laws[0];
}

// The mixing rule of a pair of two materials a and b (MercuryDPM's default mixed species,
// BaseSpecies::average): each of the law's parameters is the harmonic mean 2 / (1/a + 1/b)
// (0 when either is 0, the value itself when both are equal), except impact_speed, the larger;
// a law with `static void mix(Params&, const Params& a, const Params& b)` then refines it
// (Hertz-Mindlin: E* and G* of two elastic bodies).
inline double harmonic_mean(double a, double b) {
  if (a == b) return a;
  return a == 0.0 || b == 0.0 ? 0.0 : 2.0 / (1.0 / a + 1.0 / b);
}

// Calls f(Law{}) with the law type of k: the one place where the run-time choice becomes a type.
template <class F>
decltype(auto) with_law(LawKind k, F&& f) {
  switch (k) {
    case LawKind::hertz:
      return f(HertzMindlin{});
    case LawKind::linear_rolling:
      return f(LinearRolling{});
    case LawKind::linear_epsd:
      return f(LinearEpsd{});
    case LawKind::linear:
    default:
      return f(LinearSpringDashpot{});
  }
}

inline ContactParams mix_params(LawKind k, const ContactParams& a, const ContactParams& b) {
  ContactParams out = a;
  const LawInfo& info = law_info(k);
  for (std::size_t q = 0; q < info.param_count; ++q) {
    double ContactParams::*f = info.params[q].field;
    out.*f = f == &ContactParams::impact_speed ? std::max(a.*f, b.*f) : harmonic_mean(a.*f, b.*f);
  }
  with_law(k, [&](auto law) {
    using Law = decltype(law);
    if constexpr (requires { Law::mix(out, a, b); }) Law::mix(out, a, b);
  });
  return out;
}

}  // namespace grainflow
