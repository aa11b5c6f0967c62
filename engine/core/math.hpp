// Named constants shared by every layer.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <numbers>

namespace grainflow {

inline constexpr double pi = std::numbers::pi;

// Whether the n doubles at p are all +0 (bit for bit: a -0 is not): a spring that was never
// loaded, or was released (the engine's springs start and end at +0).
inline bool all_plus_zero(const double* p, std::size_t n) {
  std::uint64_t bits = 0;
  for (std::size_t k = 0; k < n; ++k) bits |= std::bit_cast<std::uint64_t>(p[k]);
  return bits == 0;
}

}  // namespace grainflow
