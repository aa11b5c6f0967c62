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
  if (!a.gear && a.u_f != nullptr && a.slot_f == nullptr) return kernels::correct_verlet_direct_packed<D>(a, b, e);
  return kernels::correct_body<D>(a, b, e);
}
template <int D>
GRAINFLOW_TARGET_AVX2 void predict_avx2(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  kernels::predict_body<D, true>(a, b, e, box);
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

bool cpu_has_avx512() {
#if GRAINFLOW_AVX512_KERNELS
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq");
#else
  return false;
#endif
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return "avx512";
    case Isa::avx2:
      return "avx2";
    case Isa::sse2:
      break;
  }
  return "sse2";
}

Isa choose_isa(const std::string& simd) {
  if (simd == "sse2") return Isa::sse2;
  const bool build2 = GRAINFLOW_AVX2_KERNELS != 0, build512 = GRAINFLOW_AVX512_KERNELS != 0;
  if (simd == "auto")
    return build512 && cpu_has_avx512() ? Isa::avx512 : build2 && cpu_has_avx2() ? Isa::avx2 : Isa::sse2;
  const bool want512 = simd == "avx512";
  if (!(want512 ? build512 : build2))
    throw std::runtime_error("parallel.simd = \"" + simd + "\": this build has no " + (want512 ? "AVX-512" : "AVX2") +
                             " kernels (use \"auto\" or \"sse2\")");
  if (!(want512 ? cpu_has_avx512() : cpu_has_avx2()))
    throw std::runtime_error("parallel.simd = \"" + simd + "\": this CPU has no " +
                             (want512 ? "AVX-512 (F, VL, BW, DQ)" : "AVX2") + " (use \"auto\" or \"sse2\")");
  return want512 ? Isa::avx512 : Isa::avx2;
}

template <int D>
const StateKernels<D>& state_kernels(Isa isa) {
#if GRAINFLOW_AVX2_KERNELS
  if (isa != Isa::sse2) return avx2_kernels<D>;  // (AVX-512 adds nothing to predict and correct)
#endif
  (void)isa;
  return base_kernels<D>;
}

template const StateKernels<2>& state_kernels<2>(Isa);
template const StateKernels<3>& state_kernels<3>(Isa);

}  // namespace grainflow
