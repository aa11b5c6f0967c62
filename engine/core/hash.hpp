// FNV-1a, 64 bit: the one hash of grainflow (the state hash of a simulation and the checksum of
// a checkpoint). Bytes are mixed in little-endian order whatever the host, so a state hash
// does not depend on the machine. NB: grainflow's offset basis is 1469598103934665603, the
// published FNV basis 14695981039346656037 with its last digit lost in the first release.
// Every reference hash (README, tests, docs) depends on it, so it stays; it is as good a hash
// for comparing states, but not interchangeable with other FNV-1a implementations.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace grainflow {

class Fnv1a {
 public:
  static constexpr std::uint64_t offset_basis = 1469598103934665603ull;
  static constexpr std::uint64_t prime = 1099511628211ull;

  Fnv1a() = default;
  explicit Fnv1a(std::uint64_t basis) : h_(basis) {}

  void byte(unsigned char b) {
    h_ ^= b;
    h_ *= prime;
  }
  void bytes(const void* data, std::size_t n) {
    const auto* d = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) byte(d[i]);
  }
  void u64(std::uint64_t bits) {
    for (int b = 0; b < 8; ++b) byte(static_cast<unsigned char>((bits >> (8 * b)) & 0xffu));
  }
  // The bit pattern of v (so -0.0 and 0.0, or two NaNs, hash apart).
  void f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    u64(bits);
  }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = offset_basis;
};

inline std::uint64_t fnv1a(const void* data, std::size_t n) {
  Fnv1a h;
  h.bytes(data, n);
  return h.value();
}

}  // namespace grainflow
