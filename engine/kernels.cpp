// The step's hot loops, once for baseline x86-64 and once for AVX2 (see kernels.hpp).
#include "engine/kernels.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "algorithms/integrators.hpp"
#include "algorithms/pair_contact.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(GRAINFLOW_NO_AVX2_KERNELS)
#define GRAINFLOW_AVX2_KERNELS 1
#define GRAINFLOW_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define GRAINFLOW_AVX2_KERNELS 0
#endif

#define GRAINFLOW_INLINE __attribute__((always_inline)) inline

namespace grainflow {
namespace {

// Each row's own contacts are summed at once (L); each slot keeps what its higher id gathers.
GRAINFLOW_INLINE bool slot_forces_body(const SlotForceArgs& a, std::size_t b, std::size_t e) {
  const PairInputs in(a.x, a.v, a.w, a.r);
  const std::uint32_t* __restrict row = a.row;
  const std::uint32_t* __restrict partner = a.partner;
  const double* __restrict gamma = a.gamma;
  const double* __restrict s_old = a.s_old;
  double* __restrict force = a.force;
  double* __restrict tau_hi = a.tau_hi;
  std::uint8_t* __restrict active = a.active;
  double* __restrict pf = a.pf;
  double* __restrict pt = a.pt;
  const SlotWriter out = a.out;
  const ContactParams law = a.law;
  const double h = a.dt, overlap_limit = a.max_overlap;
  bool bad = false;
  for (std::size_t i = b; i < e; ++i) {
    const double xi = in.x[2 * i], yi = in.x[2 * i + 1], ri = in.r[i];
    double flx = 0.0, fly = 0.0, tl = 0.0;
    for (std::uint32_t k = row[i]; k < row[i + 1]; ++k) {
      const std::uint32_t j = partner[k];
      const double dx = xi - in.x[2 * j], dy = yi - in.x[2 * j + 1];
      const double dist = std::sqrt(dx * dx + dy * dy);
      const double reach = ri + in.r[j];
      const bool touching = dist < reach;  // the same test as Simulation::stage_detect
      active[k] = touching;
      const double so_x = s_old[2 * k], so_y = s_old[2 * k + 1];
      if (!touching) {
        force[2 * k] = 0.0;
        force[2 * k + 1] = 0.0;
        tau_hi[k] = -0.0;
        out.open(k, so_x, so_y);
        continue;
      }
      bad |= reach - dist > overlap_limit * std::min(ri, in.r[j]);
      const PairResult pe = pair_contact(in, law, gamma[k], i, j, dx, dy, dist, so_x, so_y, h);
      flx += pe.c.fx;
      fly += pe.c.fy;
      tl += pe.tau_lo;
      force[2 * k] = pe.c.fx;
      force[2 * k + 1] = pe.c.fy;
      tau_hi[k] = pe.tau_hi;
      out.contact(k, pe, so_x, so_y);
    }
    pf[2 * i] = flx;
    pf[2 * i + 1] = fly;
    pt[i] = tl;
  }
  return bad;
}

// U (the gather of the slots in which i is the higher id, ascending lower id; open slots add
// -0, which changes no sum), then contacts + walls + gravity, then the corrector.
GRAINFLOW_INLINE bool correct_body(const CorrectArgs& a, std::size_t b, std::size_t e) {
  const GearFactors g(a.dt);
  const double h = 0.5 * a.dt, gvx = a.gx, gvy = a.gy;
  const bool use_gear = a.gear, use_gather = a.slot_f != nullptr;
  const std::uint32_t* __restrict in_row = a.in_row;
  const std::uint32_t* __restrict in_slot = a.in_slot;
  const double* __restrict slot_f = a.slot_f;
  const double* __restrict slot_t = a.slot_t;
  const double* __restrict fw = a.f_wall;
  const double* __restrict tw = a.tau_wall;
  const double* __restrict mass = a.mass;
  const double* __restrict im = a.inv_mass;
  const double* __restrict ii = a.inv_inertia;
  double* __restrict pf = a.pf;
  double* __restrict pt = a.pt;
  double* __restrict x = a.s.x;
  double* __restrict v = a.s.v;
  double* __restrict d2 = a.s.d2;
  double* __restrict d3 = a.s.d3;
  double* __restrict d4 = a.s.d4;
  double* __restrict d5 = a.s.d5;
  double* __restrict q = a.s.q;
  double* __restrict w = a.s.w;
  double* __restrict q2 = a.s.q2;
  double* __restrict q3 = a.s.q3;
  double* __restrict q4 = a.s.q4;
  double* __restrict q5 = a.s.q5;
  bool bad = false;
  for (std::size_t i = b; i < e; ++i) {
    const std::size_t cx = 2 * i, cy = 2 * i + 1;
    double fx = pf[cx], fy = pf[cy], t = pt[i];
    if (use_gather) {
      double ux = 0.0, uy = 0.0, ut = 0.0;
      for (std::uint32_t s = in_row[i]; s < in_row[i + 1]; ++s) {
        const std::uint32_t k = in_slot[s];
        ux += -slot_f[2 * k];
        uy += -slot_f[2 * k + 1];
        ut += slot_t[k];
      }
      fx = ux + fx;
      fy = uy + fy;
      t = ut + t;
    }
    fx = (fx + fw[cx]) + mass[i] * gvx;
    fy = (fy + fw[cy]) + mass[i] * gvy;
    t = t + tw[i];
    pf[cx] = fx;
    pf[cy] = fy;
    pt[i] = t;
    if (use_gear) {
      gear_correct_one(x[cx], v[cx], d2[cx], d3[cx], d4[cx], d5[cx], fx * im[i], g);
      gear_correct_one(x[cy], v[cy], d2[cy], d3[cy], d4[cy], d5[cy], fy * im[i], g);
      gear_correct_one(q[i], w[i], q2[i], q3[i], q4[i], q5[i], t * ii[i], g);
    } else {
      d2[cx] = fx * im[i];
      d2[cy] = fy * im[i];
      v[cx] += d2[cx] * h;
      v[cy] += d2[cy] * h;
      q2[i] = t * ii[i];
      w[i] += q2[i] * h;
    }
    bad |= !(std::isfinite(x[cx]) && std::isfinite(x[cy]) && std::isfinite(v[cx]) && std::isfinite(v[cy]) &&
             std::isfinite(w[i]));
  }
  return bad;
}

GRAINFLOW_INLINE void predict_body(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  const std::size_t m = e - b, o = 2 * b;
  const StateArrays& st = a.s;
  if (a.gear) {
    const GearFactors g(a.dt);
    gear_predict_flat(st.x + o, st.v + o, st.d2 + o, st.d3 + o, st.d4 + o, st.d5 + o, 2 * m, g);
    gear_predict_flat(st.q + b, st.w + b, st.q2 + b, st.q3 + b, st.q4 + b, st.q5 + b, m, g);
  } else {
    verlet_predict_flat(st.x + o, st.v + o, st.d2 + o, 2 * m, a.dt);
    verlet_predict_flat(st.q + b, st.w + b, st.q2 + b, m, a.dt);
  }
  if (!a.x_ref) return;
  const double* __restrict x = st.x;
  const double* __restrict r = a.x_ref;
  // A non-finite displacement makes the box non-finite (so the neighbour check rebuilds): the
  // comparisons are written so that NaN propagates instead of being skipped.
  double lo_x = box[0], hi_x = box[1], lo_y = box[2], hi_y = box[3], d2 = box[4];
  for (std::size_t c = 2 * b; c < 2 * e; c += 2) {
    const double dx = x[c] - r[c], dy = x[c + 1] - r[c + 1];
    d2 = std::max(d2, dx * dx + dy * dy);
    lo_x = dx < lo_x ? dx : (dx == dx ? lo_x : dx);
    hi_x = dx > hi_x ? dx : (dx == dx ? hi_x : dx);
    lo_y = dy < lo_y ? dy : (dy == dy ? lo_y : dy);
    hi_y = dy > hi_y ? dy : (dy == dy ? hi_y : dy);
  }
  box[0] = lo_x;
  box[1] = hi_x;
  box[2] = lo_y;
  box[3] = hi_y;
  box[4] = d2;
}

bool slot_forces_base(const SlotForceArgs& a, std::size_t b, std::size_t e) { return slot_forces_body(a, b, e); }
bool correct_base(const CorrectArgs& a, std::size_t b, std::size_t e) { return correct_body(a, b, e); }
void predict_base(const PredictArgs& a, std::size_t b, std::size_t e, double* box) { predict_body(a, b, e, box); }
const Kernels base_kernels{"sse2", slot_forces_base, correct_base, predict_base};

#if GRAINFLOW_AVX2_KERNELS
GRAINFLOW_TARGET_AVX2 bool slot_forces_avx2(const SlotForceArgs& a, std::size_t b, std::size_t e) {
  return slot_forces_body(a, b, e);
}
GRAINFLOW_TARGET_AVX2 bool correct_avx2(const CorrectArgs& a, std::size_t b, std::size_t e) { return correct_body(a, b, e); }
GRAINFLOW_TARGET_AVX2 void predict_avx2(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  predict_body(a, b, e, box);
}
const Kernels avx2_kernels{"avx2", slot_forces_avx2, correct_avx2, predict_avx2};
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

const Kernels& select_kernels(const std::string& simd) {
#if GRAINFLOW_AVX2_KERNELS
  if (simd == "avx2" || (simd == "auto" && cpu_has_avx2())) {
    if (!cpu_has_avx2()) throw std::runtime_error("parallel.simd = \"avx2\": this CPU has no AVX2 (use \"auto\" or \"sse2\")");
    return avx2_kernels;
  }
#else
  if (simd == "avx2") throw std::runtime_error("parallel.simd = \"avx2\": this build has no AVX2 kernels (use \"auto\" or \"sse2\")");
#endif
  return base_kernels;
}

}  // namespace grainflow
