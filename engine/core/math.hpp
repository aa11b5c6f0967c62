// Named constants shared by every layer.
#pragma once

#include <numbers>

namespace grainflow {

inline constexpr double pi = std::numbers::pi;

}  // namespace grainflow
