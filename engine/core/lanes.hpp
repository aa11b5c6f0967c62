// The arithmetic a contact law is written in: `double` (one contact) or, on x86-64 with GCC or
// Clang, `Pack4` (four contacts in one AVX register, the packed pair kernel). A law written with
// these few operations compiles to both, and each lane of the packed code does exactly the
// scalar code's operations in the scalar code's order: +, -, *, / and sqrt are correctly rounded
// in both, no FMA is formed (the packed kernels are compiled for AVX2 without FMA), and the
// branches are selects. So the two give the same bits (tests/parallel/test_backends.cpp, "the
// AVX2 and the baseline kernels give one hash" and "the packed pair kernel ..."; per lane,
// tests/physics/laws/test_lanes.cpp).
//
//   select(m, a, b)  m ? a : b per lane       lanes::sqrt(x)  the correctly rounded root
//   splat<T>(c)      the constant c in every lane
//   any(m)           some lane has m           (for skipping work no lane needs)
//
// A comparison of two T gives Mask<T> (bool for double); masks combine with & and |.
#pragma once

#include <cmath>
#include <type_traits>

namespace grainflow::lanes {

template <class T>
struct Traits;
template <>
struct Traits<double> {
  using mask = bool;
};
template <class T>
using Mask = typename Traits<T>::mask;
template <class T>
inline constexpr bool is_scalar = std::is_same_v<T, double>;

#define GRAINFLOW_LANES_INLINE __attribute__((always_inline)) inline

GRAINFLOW_LANES_INLINE double select(bool m, double a, double b) { return m ? a : b; }
GRAINFLOW_LANES_INLINE double sqrt(double x) { return std::sqrt(x); }
GRAINFLOW_LANES_INLINE bool any(bool m) { return m; }
template <class T>
GRAINFLOW_LANES_INLINE T splat(double c) {
  if constexpr (is_scalar<T>)
    return c;
  else
    return T{} + c;
}

#if (defined(__x86_64__) && defined(__GNUC__)) && !defined(GRAINFLOW_NO_AVX2_KERNELS)
#define GRAINFLOW_LANES_PACK4 1
// (-Wpsabi: "AVX vector return without AVX enabled changes the ABI"; these are always inlined
// into AVX2 code, so no call passes a Pack4 across the ABI.)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
// GCC/Clang vector extensions: arithmetic, comparisons (a mask of 0 / -1 per lane) and the
// ternary on masks are per lane; a scalar operand is broadcast. The functions carry no target
// attribute (an always-inline callee may not have more ISA than its caller, and the laws that
// call these have none): they are inlined into the AVX2 kernels, which compile them to AVX.
typedef double Pack4 __attribute__((vector_size(32)));
typedef long long Mask4 __attribute__((vector_size(32)));
template <>
struct Traits<Pack4> {
  using mask = Mask4;
};
GRAINFLOW_LANES_INLINE Pack4 select(Mask4 m, Pack4 a, Pack4 b) { return m ? a : b; }
GRAINFLOW_LANES_INLINE Pack4 sqrt(Pack4 x) {
  return Pack4{__builtin_sqrt(x[0]), __builtin_sqrt(x[1]), __builtin_sqrt(x[2]), __builtin_sqrt(x[3])};
}
GRAINFLOW_LANES_INLINE bool any(Mask4 m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }
// Four consecutive doubles (any alignment).
GRAINFLOW_LANES_INLINE Pack4 load4(const double* p) {
  Pack4 o;
  __builtin_memcpy(&o, p, sizeof o);
  return o;
}
GRAINFLOW_LANES_INLINE void store4(double* p, Pack4 o) { __builtin_memcpy(p, &o, sizeof o); }
#pragma GCC diagnostic pop
#else
#define GRAINFLOW_LANES_PACK4 0
#endif

}  // namespace grainflow::lanes
