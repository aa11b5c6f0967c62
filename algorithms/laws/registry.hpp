// The registry of contact laws: one row per law (its name, its parameter table with the
// validation of each key, and the dispatch from the run-time choice to the law's type). Adding
// a law: its file in algorithms/laws/, one enumerator, one row in `laws`, one case in with_law.
#pragma once

#include <array>
#include <string_view>

#include "algorithms/laws/linear_spring.hpp"

namespace grainflow {

enum class LawKind { linear };

// One parameter of a law: the TOML key (in [material] and [walls]), the field, its constraint
// and the text of its meaning (for `grainflow config --defaults` and the README).
struct LawParam {
  enum class Check { positive, non_negative };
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
    {"tangential_damping", &ContactParams::gamma_t, LawParam::Check::non_negative,
     "tangential viscous damping (force per velocity)"},
    {"friction", &ContactParams::mu, LawParam::Check::non_negative, "Coulomb friction coefficient mu"},
};

inline constexpr std::array<LawInfo, 1> laws{{
    {LinearSpringDashpot::name, LawKind::linear, linear_params, std::size(linear_params),
     "linear spring-dashpot normal force, Cundall-Strack tangential spring, Coulomb cap (the paper)"},
}};

inline const LawInfo& law_info(LawKind k) {
  for (const auto& l : laws)
    if (l.kind == k) return l;
  return laws[0];
}

// Calls f(Law{}) with the law type of k: the one place where the run-time choice becomes a type.
template <class F>
decltype(auto) with_law(LawKind k, F&& f) {
  switch (k) {
    case LawKind::linear:
    default:
      return f(LinearSpringDashpot{});
  }
}

}  // namespace grainflow
