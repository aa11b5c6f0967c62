// The state kernels (predict, correct), once for baseline x86-64 and once for AVX2, for D = 2
// and D = 3 (see kernels.hpp).
#include "engine/sim/kernels.hpp"

#include <stdexcept>

#include "engine/sim/kernels_impl.hpp"

namespace grainflow {
namespace {

template <int D>
bool correct_base(const CorrectArgs<D>& a, std::size_t b, std::size_t e) {
  return kernels::correct_body<D>(a, b, e);
}
template <int D>
void predict_base(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  kernels::predict_body<D>(a, b, e, box);
}
void orient_base(double* q, const double* w, std::size_t b, std::size_t e, double dt) {
  kernels::orient_body(q, w, b, e, dt);
}
template <int D>
const StateKernels<D> base_kernels{"sse2", correct_base<D>, predict_base<D>, D == 3 ? orient_base : nullptr};

#if GRAINFLOW_AVX2_KERNELS
template <int D>
GRAINFLOW_TARGET_AVX2 bool correct_avx2(const CorrectArgs<D>& a, std::size_t b, std::size_t e) {
  return kernels::correct_body<D>(a, b, e);
}
template <int D>
GRAINFLOW_TARGET_AVX2 void predict_avx2(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  kernels::predict_body<D>(a, b, e, box);
}
GRAINFLOW_TARGET_AVX2 void orient_avx2(double* q, const double* w, std::size_t b, std::size_t e, double dt) {
  kernels::orient_packed(q, w, b, e, dt);
}
template <int D>
const StateKernels<D> avx2_kernels{"avx2", correct_avx2<D>, predict_avx2<D>, D == 3 ? orient_avx2 : nullptr};
#endif

}  // namespace

bool cpu_has_avx2() {
#if GRAINFLOW_AVX2_KERNELS
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

bool use_avx2(const std::string& simd) {
#if GRAINFLOW_AVX2_KERNELS
  if (simd == "avx2" || (simd == "auto" && cpu_has_avx2())) {
    if (!cpu_has_avx2())
      throw std::runtime_error("parallel.simd = \"avx2\": this CPU has no AVX2 (use \"auto\" or \"sse2\")");
    return true;
  }
#else
  if (simd == "avx2")
    throw std::runtime_error("parallel.simd = \"avx2\": this build has no AVX2 kernels (use \"auto\" or \"sse2\")");
#endif
  return false;
}

template <int D>
const StateKernels<D>& state_kernels(bool avx2) {
#if GRAINFLOW_AVX2_KERNELS
  if (avx2) return avx2_kernels<D>;
#endif
  (void)avx2;
  return base_kernels<D>;
}

template const StateKernels<2>& state_kernels<2>(bool);
template const StateKernels<3>& state_kernels<3>(bool);

}  // namespace grainflow
