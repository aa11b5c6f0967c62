// The bodies of the hot loops (see kernels.hpp): templates over the dimension and, for the
// contact loops, the law. Private to the engine: included by kernels.cpp (state kernels) and
// contact_model.cpp (one instantiation per registered law).
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "algorithms/integrators/integrators.hpp"
#include "algorithms/laws/contact.hpp"
#include "algorithms/laws/registry.hpp"
#include "engine/sim/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(GRAINFLOW_NO_AVX2_KERNELS)
#define GRAINFLOW_AVX2_KERNELS 1
#define GRAINFLOW_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define GRAINFLOW_AVX2_KERNELS 0
#endif

// AVX-512 (F, VL, BW, DQ): the packed pair kernel's candidate test, eight at a time. GCC only:
// the kernel compiles a second time under `#pragma GCC target`, which Clang ignores (the
// fuzzing build is Clang's: it gets the AVX2 kernels, and "auto" picks AVX2 there).
#if GRAINFLOW_AVX2_KERNELS && !defined(__clang__) && !defined(GRAINFLOW_NO_AVX512_KERNELS)
#define GRAINFLOW_AVX512_KERNELS 1
#define GRAINFLOW_AVX512_ISA "avx2,avx512f,avx512vl,avx512bw,avx512dq"
#define GRAINFLOW_TARGET_AVX512 __attribute__((target(GRAINFLOW_AVX512_ISA)))
#include <immintrin.h>
#else
#define GRAINFLOW_AVX512_KERNELS 0
#endif

#define GRAINFLOW_INLINE __attribute__((always_inline)) inline
// A lambda of a kernel: inlined, so that it is compiled for the kernel's instruction set.
#define GRAINFLOW_INLINE_LAMBDA __attribute__((always_inline))
#if GRAINFLOW_AVX512_KERNELS
#define GRAINFLOW_INLINE_LAMBDA_AVX512 __attribute__((always_inline, target(GRAINFLOW_AVX512_ISA)))
#endif

// (The packed kernels' lambdas and helpers pass Pack4 values; they are all inlined into AVX2
// functions, so no call passes one across the ABI that -Wpsabi warns about.)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

namespace grainflow::kernels {

template <int D>
inline constexpr int R = rot_dofs<D>;

template <class Law, int D>
using History = typename Law::template History<D>;

// A law's History and PairConstants are plain structs of doubles (checked in contact_model.cpp);
// they are loaded and stored double by double, so the values go straight into floating-point
// registers (a memcpy of the struct went through integer registers: +20 % time in the forces).
template <class T>
GRAINFLOW_INLINE T load_doubles(const double* __restrict src) {
  static_assert(sizeof(T) % sizeof(double) == 0);
  T o;
  double* dst = reinterpret_cast<double*>(&o);
  for (std::size_t c = 0; c < sizeof(T) / sizeof(double); ++c) dst[c] = src[c];
  return o;
}
template <class T>
GRAINFLOW_INLINE void store_doubles(double* __restrict dst, const T& o) {
  const double* src = reinterpret_cast<const double*>(&o);
  for (std::size_t c = 0; c < sizeof(T) / sizeof(double); ++c) dst[c] = src[c];
}
template <class Law, int D>
GRAINFLOW_INLINE History<Law, D> load_history(const double* h) {
  return load_doubles<History<Law, D>>(h);
}
template <class Law, int D>
GRAINFLOW_INLINE void store_history(double* h, const History<Law, D>& o) {
  store_doubles(h, o);
}
template <class Law>
GRAINFLOW_INLINE typename Law::PairConstants load_constants(const double* c) {
  return load_doubles<typename Law::PairConstants>(c);
}

// A law's records for lanes type T: for double its own History<D> / PairConstants, for a pack
// the History<D, T> / PairConstantsT<T> of a law written for any T (law_packs).
template <class Law, int D, class T>
struct RecordsOf {
  using history = typename Law::template History<D, T>;
  using constants = typename Law::template PairConstantsT<T>;
};
template <class Law, int D>
struct RecordsOf<Law, D, double> {
  using history = typename Law::template History<D>;
  using constants = typename Law::PairConstants;
};

// A pair (lo, hi), lo < hi, at separation d = x_lo - x_hi, |d| = dist: the law's result and
// the torques on both sides. Both force modes call this with the same arguments, so action
// and reaction are bit-for-bit opposite; the packed kernel calls pair_core with four pairs in
// the lanes of T, the others with T = double.
template <int D, class T = double>
struct PairEval {
  ContactForce<D, T> c;
  T n[D];
  T delta;
  T w_rel[R<D>];  // a rolling law's relative spin (its energy budget)
  T tau_lo[R<D>], tau_hi[R<D>];
};

template <class Law, int D, class T>
GRAINFLOW_INLINE PairEval<D, T> pair_core(const typename Law::Params& law,
                                          const typename RecordsOf<Law, D, T>::constants& pc, const T d[D], T dist,
                                          T rl, T rh, const T vl[D], const T vh[D], const T wl[R<D>], const T wh[R<D>],
                                          const typename RecordsOf<Law, D, T>::history& old,
                                          typename RecordsOf<Law, D, T>::history& next, double dt) {
  PairEval<D, T> e;
  ContactGeometry<D, T> g;
  const T inv = 1.0 / dist;
  for (int c = 0; c < D; ++c) e.n[c] = g.n[c] = d[c] * inv;
  e.delta = g.delta = (rl + rh) - dist;
  // Lever arms from each centre to the contact point, the middle of the overlap: they sum to
  // the centre distance, so the pair's torques about any point cancel and angular momentum is
  // conserved (the full radii, material.lever_arm = "radius", leave a torque delta x F_t per
  // contact). lever_overlap is 0.5 or 0: r - 0.5 delta as before, or r exactly.
  const T al = rl - law.lever_overlap * e.delta, ah = rh - law.lever_overlap * e.delta;
  for (int c = 0; c < D; ++c) g.dv[c] = vl[c] - vh[c];
  if constexpr (D == 2) {
    g.spin.s = wl[0] * al + wh[0] * ah;
  } else {
    for (int c = 0; c < 3; ++c) g.spin.s[c] = wl[c] * al + wh[c] * ah;
  }
  if constexpr (law_rolls<Law>)
    for (int c = 0; c < R<D>; ++c) e.w_rel[c] = g.w_rel[c] = wl[c] - wh[c];
  e.c = Law::evaluate(law, pc, g, old, next, dt);
  const TorqueFactor<D, T> t = torque_factor<D, T>(e.n, e.c.ft);
  if constexpr (D == 2) {
    e.tau_lo[0] = -(al * t.t);
    e.tau_hi[0] = -(ah * t.t);
  } else {
    for (int c = 0; c < 3; ++c) {
      e.tau_lo[c] = -(al * t.t[c]);
      e.tau_hi[c] = -(ah * t.t[c]);
    }
  }
  if constexpr (law_rolls<Law>)  // a couple: equal and opposite, no net torque
    for (int c = 0; c < R<D>; ++c) {
      e.tau_lo[c] += e.c.tr[c];
      e.tau_hi[c] -= e.c.tr[c];
    }
  return e;
}

template <class Law, int D>
GRAINFLOW_INLINE PairEval<D> pair_eval(const double* __restrict v, const double* __restrict w,
                                       const double* __restrict r, const typename Law::Params& law,
                                       const typename Law::PairConstants& pc, std::size_t lo, std::size_t hi,
                                       const double d[D], double dist, const History<Law, D>& old,
                                       History<Law, D>& next, double dt) {
  return pair_core<Law, D, double>(law, pc, d, dist, r[lo], r[hi], v + D * lo, v + D * hi, w + R<D> * lo, w + R<D> * hi,
                                   old, next, dt);
}

// A rolling law's dissipation in one step: the work its couple takes from the relative
// rotation, -(M . w_rel) dt, less what its spring stored (rolling_energy, 0 for a law without).
template <class Law, int D>
GRAINFLOW_INLINE double rolling_dissipation(const typename Law::Params& law, const typename Law::PairConstants& pc,
                                            const ContactForce<D>& c, const double* w_rel, double dt,
                                            const History<Law, D>& old, const History<Law, D>& next) {
  double p = c.tr[0] * w_rel[0];
  for (int k = 1; k < R<D>; ++k) p += c.tr[k] * w_rel[k];
  return -p * dt - (law_rolling_energy<Law, D>(law, pc, next) - law_rolling_energy<Law, D>(law, pc, old));
}

// Books a slot: not in contact (the history is gone; energy budget: all of it dissipated).
template <class Law, int D>
GRAINFLOW_INLINE void book_open(const SlotOutputs<D>& out, const typename Law::Params& law, const double* constants_k,
                                std::size_t k, const History<Law, D>& old) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  for (std::size_t c = 0; c < hs; ++c) out.h_new[hs * k + c] = 0.0;
  if (out.bud_dn) {
    out.bud_dn[k] = 0.0;
    for (int c = 0; c < D; ++c) out.bud_ft[D * k + c] = 0.0;
    out.bud_ds[k] = -Law::tangential_energy(law, old);
    if constexpr (law_rolls<Law>)
      if (out.bud_dr) out.bud_dr[k] = law_rolling_energy<Law, D>(law, load_constants<Law>(constants_k), old);
  }
}

template <class Law, int D>
GRAINFLOW_INLINE void book_contact(const SlotOutputs<D>& out, const typename Law::Params& law,
                                   const typename Law::PairConstants& pc, std::size_t k, const PairEval<D>& e,
                                   const History<Law, D>& old, const History<Law, D>& next, double dt) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  store_history<Law, D>(out.h_new + hs * k, next);
  if (out.force)
    for (int c = 0; c < D; ++c) out.force[D * k + c] = e.c.f[c];
  if (out.sliding) out.sliding[k] = e.c.sliding;  // (null on a fused step without the energy budget)
  if (out.fn) {                                   // (null when no frame reads them, or on a fused step)
    out.fn[k] = e.c.fn;
    double ft2 = e.c.ft[0] * e.c.ft[0];
    for (int c = 1; c < D; ++c) ft2 += e.c.ft[c] * e.c.ft[c];
    out.ft2[k] = ft2;
  }
  if (out.bud_dn) {
    out.bud_dn[k] = e.c.fn - Law::elastic_normal_force(law, pc, e.delta);
    for (int c = 0; c < D; ++c) {
      out.bud_ft[D * k + c] = e.c.ft[c];
      out.bud_n[D * k + c] = e.n[c];
    }
    out.bud_ds[k] = Law::tangential_energy_change(law, next, old);
    out.bud_delta[k] = e.delta;
    if constexpr (law_rolls<Law>)
      if (out.bud_dr) out.bud_dr[k] = rolling_dissipation<Law, D>(law, pc, e.c, e.w_rel, dt, old, next);
  }
}

template <int D>
GRAINFLOW_INLINE double distance(const double d[D]) {
  double s = d[0] * d[0];
  for (int c = 1; c < D; ++c) s += d[c] * d[c];
  return std::sqrt(s);
}

// The slots kernels' contact test of a candidate at separation d = x_i - x_j: a candidate
// clearly out of reach is open without the square root (d2 above reach^2 (1 + 2^-50), rounded,
// is above the exact reach^2, so sqrt(d2) >= reach as well: the same answer as the test,
// bit for bit); else touching when the distance is below the reach.
template <int D>
struct SlotTest {
  double d[D];
  double dist;  // (reach when clearly apart)
  bool touching;
};
template <int D>
GRAINFLOW_INLINE SlotTest<D> slot_test(const double* xi, const double* xj, double reach) {
  SlotTest<D> t;
  for (int c = 0; c < D; ++c) t.d[c] = xi[c] - xj[c];
  double d2 = t.d[0] * t.d[0];  // the sum distance() takes the root of
  for (int c = 1; c < D; ++c) d2 += t.d[c] * t.d[c];
  const bool far = d2 > reach * reach * (1.0 + 0x1p-50);
  t.dist = far ? reach : std::sqrt(d2);
  t.touching = !far && t.dist < reach;
  return t;
}

// Slots mode: each row's own contacts are summed at once (L); each slot keeps what its higher
// id gathers in correct (U). The contact test is fused in (same test as the detect stage).
template <class Law, int D, bool Multi>
GRAINFLOW_INLINE bool slot_forces_body(const SlotForceArgs<D>& a, const typename Law::Params* table, std::size_t b,
                                       std::size_t e) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr std::size_t cs = sizeof(typename Law::PairConstants) / sizeof(double);
  const double* __restrict x = a.x;
  const double* __restrict v = a.v;
  const double* __restrict w = a.w;
  const double* __restrict r = a.r;
  const std::uint32_t* __restrict row = a.row;
  const std::uint32_t* __restrict partner = a.partner;
  const double* __restrict constants = a.constants;
  const double* h_old = a.h_old;  // (no restrict: the slots mode updates the history in place)
  double* __restrict force = a.force;
  double* __restrict tau_hi = a.tau_hi;
  double* __restrict u_f = a.u_f;
  double* __restrict u_t = a.u_t;
  const bool direct = u_f != nullptr;
  // Tiled: a partner at or beyond e is a crossing, evaluated by cross_forces (none without tiles).
  const std::size_t cross_from = a.cross_f ? e : ~std::size_t{0};
  const double* __restrict cross_f = a.cross_f;
  const double* __restrict cross_tlo = a.cross_tlo;
  std::size_t cx = a.cross_at;
  std::uint8_t* __restrict active = a.active;
  double* __restrict pf = a.pf;
  double* __restrict pt = a.pt;
  const SlotOutputs<D> out = a.out;
  const typename Law::Params law0 = table[0];
  const std::uint8_t* __restrict mat = a.material;
  const std::size_t nm = static_cast<std::size_t>(a.materials);
  const double h = a.dt, overlap_limit = a.max_overlap;
  bool bad = false;
  for (std::size_t i = b; i < e; ++i) {
    double xi[D];
    for (int c = 0; c < D; ++c) xi[c] = x[D * i + c];
    const double ri = r[i];
    double fl[D] = {}, tl[R<D>] = {};
    const typename Law::Params* row_table = Multi ? table + nm * mat[i] : table;
    for (std::uint32_t k = row[i]; k < row[i + 1]; ++k) {
      const std::uint32_t j = partner[k];
      if (j >= cross_from) [[unlikely]] {  // (an open crossing stored +0: adding it changes no sum)
        for (int c = 0; c < D; ++c) fl[c] += cross_f[D * cx + c];
        for (int c = 0; c < R<D>; ++c) tl[c] += cross_tlo[R<D> * cx + c];
        ++cx;
        continue;
      }
      const typename Law::Params& law = Multi ? row_table[mat[j]] : law0;
      const double reach = ri + r[j];
      const SlotTest<D> st = slot_test<D>(xi, x + D * j, reach);
      const double* d = st.d;
      const double dist = st.dist;
      const bool touching = st.touching;
      active[k] = touching;
      const History<Law, D> old = load_history<Law, D>(h_old + hs * k);
      if (!touching) {
        if (force)
          for (int c = 0; c < D; ++c) force[D * k + c] = 0.0;
        if (!direct)
          for (int c = 0; c < R<D>; ++c) tau_hi[R<D> * k + c] = -0.0;
        book_open<Law, D>(out, law, constants + cs * k, k, old);
        continue;
      }
      bad |= reach - dist > overlap_limit * std::min(ri, r[j]);
      History<Law, D> next;
      const typename Law::PairConstants pc = load_constants<Law>(constants + cs * k);
      const PairEval<D> pe = pair_eval<Law, D>(v, w, r, law, pc, i, j, d, dist, old, next, h);
      for (int c = 0; c < D; ++c) fl[c] += pe.c.f[c];
      for (int c = 0; c < R<D>; ++c) tl[c] += pe.tau_lo[c];
      if (direct) {
        for (int c = 0; c < D; ++c) u_f[D * j + c] += -pe.c.f[c];
        for (int c = 0; c < R<D>; ++c) u_t[R<D> * j + c] += pe.tau_hi[c];
      } else {
        for (int c = 0; c < R<D>; ++c) tau_hi[R<D> * k + c] = pe.tau_hi[c];
      }
      if (force)
        for (int c = 0; c < D; ++c) force[D * k + c] = pe.c.f[c];
      book_contact<Law, D>(out, law, pc, k, pe, old, next, h);
    }
    for (int c = 0; c < D; ++c) pf[D * i + c] = fl[c];
    for (int c = 0; c < R<D>; ++c) pt[R<D> * i + c] = tl[c];
  }
  return bad;
}

// A tiled step's crossings [b, e) (SlotForceArgs::cross_slot): each evaluated as
// slot_forces_body evaluates it (the same test and law, the same history and outputs), its
// force and torques kept for the two tiles that sum them; an open one keeps +0, +0 and -0,
// which change no sum. The slot's force too when a frame reads it (SlotForceArgs::force).
template <class Law, int D, bool Multi>
GRAINFLOW_INLINE bool cross_forces_body(const SlotForceArgs<D>& a, const typename Law::Params* table, std::size_t b,
                                        std::size_t e) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr std::size_t cs = sizeof(typename Law::PairConstants) / sizeof(double);
  const double* __restrict x = a.x;
  const double* __restrict r = a.r;
  const std::uint32_t* __restrict partner = a.partner;
  const double* __restrict constants = a.constants;
  const double* h_old = a.h_old;  // (updated in place)
  const SlotOutputs<D> out = a.out;
  const std::size_t nm = static_cast<std::size_t>(a.materials);
  const double h = a.dt, overlap_limit = a.max_overlap;
  bool bad = false;
  for (std::size_t cx = b; cx < e; ++cx) {
    const std::size_t k = a.cross_slot[cx], i = a.cross_row[cx];
    const std::uint32_t j = partner[k];
    const typename Law::Params& law = Multi ? table[nm * a.material[i] + a.material[j]] : table[0];
    double* __restrict f = a.cross_f + D * cx;
    double* __restrict tlo = a.cross_tlo + R<D> * cx;
    double* __restrict thi = a.cross_thi + R<D> * cx;
    const double reach = r[i] + r[j];
    const SlotTest<D> st = slot_test<D>(x + D * i, x + D * j, reach);
    const double dist = st.dist;
    const bool touching = st.touching;
    a.active[k] = touching;
    const History<Law, D> old = load_history<Law, D>(h_old + hs * k);
    if (!touching) {
      if (a.force)
        for (int c = 0; c < D; ++c) a.force[D * k + c] = 0.0;
      for (int c = 0; c < D; ++c) f[c] = 0.0;
      for (int c = 0; c < R<D>; ++c) tlo[c] = 0.0;
      for (int c = 0; c < R<D>; ++c) thi[c] = -0.0;
      book_open<Law, D>(out, law, constants + cs * k, k, old);
      continue;
    }
    bad |= reach - dist > overlap_limit * std::min(r[i], r[j]);
    History<Law, D> next;
    const typename Law::PairConstants pc = load_constants<Law>(constants + cs * k);
    const PairEval<D> pe = pair_eval<Law, D>(a.v, a.w, r, law, pc, i, j, st.d, dist, old, next, h);
    for (int c = 0; c < D; ++c) f[c] = pe.c.f[c];
    if (a.force)
      for (int c = 0; c < D; ++c) a.force[D * k + c] = pe.c.f[c];
    for (int c = 0; c < R<D>; ++c) tlo[c] = pe.tau_lo[c];
    for (int c = 0; c < R<D>; ++c) thi[c] = pe.tau_hi[c];
    book_contact<Law, D>(out, law, pc, k, pe, old, next, h);
  }
  return bad;
}

#if GRAINFLOW_LANES_PACK4
#define GRAINFLOW_PACKED_KERNEL slot_forces_packed
#include "engine/sim/kernels_packed.hpp"  // NOLINT(build/include): included twice
#undef GRAINFLOW_PACKED_KERNEL
#if GRAINFLOW_AVX512_KERNELS
#pragma GCC push_options
#pragma GCC target("avx2,avx512f,avx512vl,avx512bw,avx512dq")
#define GRAINFLOW_PACKED_KERNEL slot_forces_packed_wide
#include "engine/sim/kernels_packed.hpp"  // NOLINT(build/include): included twice
#undef GRAINFLOW_PACKED_KERNEL
#pragma GCC pop_options
#endif
#endif

// The paper's way: each particle's loop computes its own action and reaction, so every contact
// is evaluated twice and no two tasks write the same particle. The lower id owns the history.
template <class Law, int D, bool Multi>
GRAINFLOW_INLINE void pair_twice_body(const PairTwiceArgs<D>& a, const typename Law::Params* table, std::size_t b,
                                      std::size_t e) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr std::size_t cs = sizeof(typename Law::PairConstants) / sizeof(double);
  for (std::size_t i = b; i < e; ++i) {
    double fu[D] = {}, fl[D] = {}, tu[R<D>] = {}, tl[R<D>] = {};
    for (std::uint32_t s = a.adj_row[i]; s < a.adj_row[i + 1]; ++s) {
      const std::uint32_t j = a.adj_partner[s], k = a.adj_slot[s];
      const bool lower = i < j;
      const typename Law::Params& law =
          Multi ? table[static_cast<std::size_t>(a.materials) * a.material[i] + a.material[j]] : table[0];
      const History<Law, D> old = load_history<Law, D>(a.h_old + hs * k);
      if (!a.active[k]) {
        if (lower) book_open<Law, D>(a.out, law, a.constants + cs * k, k, old);
        continue;
      }
      const std::size_t lo = lower ? i : j, hi = lower ? j : i;
      double d[D];
      for (int c = 0; c < D; ++c) d[c] = a.x[D * lo + c] - a.x[D * hi + c];
      const double dist = distance<D>(d);
      History<Law, D> next;
      const typename Law::PairConstants pc = load_constants<Law>(a.constants + cs * k);
      const PairEval<D> pe = pair_eval<Law, D>(a.v, a.w, a.r, law, pc, lo, hi, d, dist, old, next, a.dt);
      if (lower) {
        for (int c = 0; c < D; ++c) fl[c] += pe.c.f[c];
        for (int c = 0; c < R<D>; ++c) tl[c] += pe.tau_lo[c];
        book_contact<Law, D>(a.out, law, pc, k, pe, old, next, a.dt);
      } else {
        for (int c = 0; c < D; ++c) fu[c] += -pe.c.f[c];
        for (int c = 0; c < R<D>; ++c) tu[c] += pe.tau_hi[c];
      }
    }
    for (int c = 0; c < D; ++c) a.pf[D * i + c] = fu[c] + fl[c];
    for (int c = 0; c < R<D>; ++c) a.pt[R<D> * i + c] = tu[c] + tl[c];
  }
}

// Failure path only: keeps the lowest flagged particle (and its wall) for the message.
inline void atomic_min_escape(std::uint64_t* a, std::uint32_t particle, int wall) {
  const std::uint64_t v = (static_cast<std::uint64_t>(particle) << 8) | static_cast<std::uint64_t>(wall);
  std::atomic_ref<std::uint64_t> ref(*a);
  std::uint64_t cur = ref.load(std::memory_order_relaxed);
  while (v < cur && !ref.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

// What one grain's wall contacts add up to (in wall order).
template <int D>
struct WallSums {
  double f[D] = {}, tau[R<D>] = {};
  double power = 0.0;
  std::uint8_t touching = 0, slides = 0;
  int flags = 0;
};

// One grain-wall contact (enabled wall m, grain i, candidate c) of law Law: the same law with side
// j a wall (radius 0, no spin, the wall's velocity). cs and hs: the strides of the wall constants
// and histories per (candidate, wall id) slot.
template <class Law, int D>
GRAINFLOW_INLINE void wall_contact(const WallForceArgs<D>& a, const typename Law::Params& law, int m, std::size_t i,
                                   std::size_t c, std::size_t cs, std::size_t hs, WallSums<D>& sum) {
  constexpr std::size_t own_hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr int W = 2 * D;
  const int wid = a.wall_id[m];
  const std::size_t slot = W * c + static_cast<std::size_t>(wid);
  const typename Law::PairConstants pc = load_constants<Law>(a.constants + cs * slot);
  double* hist = a.history + hs * slot;
  const History<Law, D> old = load_history<Law, D>(hist);
  const double r = a.r[i];
  double dist = (a.x[D * i] - a.point[m][0]) * a.normal[m][0];
  for (int k = 1; k < D; ++k) dist += (a.x[D * i + k] - a.point[m][k]) * a.normal[m][k];
  const double delta = r - dist;
  if (!(delta > 0.0)) {
    if (a.bud_dn) {
      a.bud_dn[slot] = 0.0;
      for (int k = 0; k < D; ++k) a.bud_ft[D * slot + k] = 0.0;
      a.bud_ds[slot] = -Law::tangential_energy(law, old);
      if constexpr (law_rolls<Law>)
        if (a.bud_dr) a.bud_dr[slot] = law_rolling_energy<Law, D>(law, pc, old);
    }
    for (std::size_t k = 0; k < own_hs; ++k) hist[k] = 0.0;
    return;
  }
  if (delta > a.max_overlap * r) {
    sum.flags |= dist < 0 ? wall_guard_escape : wall_guard_overlap;
    if (dist < 0) atomic_min_escape(a.escaped, static_cast<std::uint32_t>(i), wid);
  }
  ContactGeometry<D> g;
  for (int k = 0; k < D; ++k) g.n[k] = a.normal[m][k];
  g.delta = delta;
  for (int k = 0; k < D; ++k) g.dv[k] = a.v[D * i + k] - a.velocity[m][k];
  // The lever arm: centre to the contact point on the wall (or the radius, material.lever_arm).
  const double arm = law.lever_overlap == 0.0 ? r : dist;
  if constexpr (D == 2) {
    g.spin.s = a.w[i] * arm;
  } else {
    for (int k = 0; k < 3; ++k) g.spin.s[k] = a.w[3 * i + k] * arm;
  }
  if constexpr (law_rolls<Law>)
    for (int k = 0; k < R<D>; ++k) g.w_rel[k] = a.w[R<D> * i + k];  // the wall does not turn
  History<Law, D> next;
  const ContactForce<D> cf = Law::evaluate(law, pc, g, old, next, a.dt);
  if (a.bud_dn) {
    a.bud_delta[slot] = delta;
    a.bud_dn[slot] = cf.fn - Law::elastic_normal_force(law, pc, delta);
    for (int k = 0; k < D; ++k) a.bud_ft[D * slot + k] = cf.ft[k];
    a.bud_ds[slot] = Law::tangential_energy_change(law, next, old);
    if constexpr (law_rolls<Law>)
      if (a.bud_dr) a.bud_dr[slot] = rolling_dissipation<Law, D>(law, pc, cf, g.w_rel, a.dt, old, next);
    if (cf.sliding) sum.slides |= static_cast<std::uint8_t>(1u << wid);
  }
  store_history<Law, D>(hist, next);
  for (int k = 0; k < D; ++k) sum.f[k] += cf.f[k];
  if (a.contact_force)
    for (int k = 0; k < D; ++k) a.contact_force[D * slot + k] = cf.f[k];
  const TorqueFactor<D> t = torque_factor<D>(g.n, cf.ft);
  if constexpr (D == 2) {
    sum.tau[0] += -(arm * t.t);
  } else {
    for (int k = 0; k < 3; ++k) sum.tau[k] += -(arm * t.t[k]);
  }
  if constexpr (law_rolls<Law>)
    for (int k = 0; k < R<D>; ++k) sum.tau[k] += cf.tr[k];
  double pw = cf.f[0] * a.velocity[m][0];
  for (int k = 1; k < D; ++k) pw += cf.f[k] * a.velocity[m][k];
  sum.power += pw;
  sum.touching |= static_cast<std::uint8_t>(1u << wid);
}

template <int D>
GRAINFLOW_INLINE void store_wall_sums(const WallForceArgs<D>& a, std::size_t i, const WallSums<D>& s) {
  for (int k = 0; k < D; ++k) a.f_wall[D * i + k] = s.f[k];
  for (int k = 0; k < R<D>; ++k) a.tau_wall[R<D> * i + k] = s.tau[k];
  a.power[i] = s.power;
  a.active[i] = s.touching;
  if (a.bud_dn) a.sliding[i] = s.slides;
}

// The grains [b, e) of the wall candidates, each against every enabled wall in order:
// contact(m, i, params, sum) evaluates enabled wall m. Each wall has its own parameters, and
// with several materials each (wall, material) its own.
template <int D, bool Multi, class Params, class Contact>
GRAINFLOW_INLINE int wall_loop(const WallForceArgs<D>& a, const Params* laws, std::size_t b, std::size_t e,
                               Contact&& contact) {
  int flags = 0;
  for (std::size_t c = b; c < e; ++c) {
    const std::size_t i = a.ids ? a.ids[c] : c;
    WallSums<D> sum;
    const unsigned near = a.near ? a.near[c] : ~0u;
    for (int m = 0; m < a.walls; ++m) {
      const auto wid = static_cast<std::size_t>(a.wall_id[m]);
      if (!(near >> wid & 1u)) continue;
      const Params& law = Multi ? laws[wid * static_cast<std::size_t>(a.materials) + a.material[i]] : laws[wid];
      contact(m, i, c, law, sum);
    }
    store_wall_sums<D>(a, i, sum);
    flags |= sum.flags;
  }
  return flags;
}

// Wall contacts of one law for every wall.
template <class Law, int D, bool Multi>
GRAINFLOW_INLINE int wall_forces_body(const WallForceArgs<D>& a, const typename Law::Params* laws, std::size_t b,
                                      std::size_t e) {
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr std::size_t cs = sizeof(typename Law::PairConstants) / sizeof(double);
  return wall_loop<D, Multi>(
      a, laws, b, e, [&](int m, std::size_t i, std::size_t c, const typename Law::Params& law, WallSums<D>& sum) {
        wall_contact<Law, D>(a, law, m, i, c, cs, hs, sum);
      });
}

// Walls of different laws ([walls.bottom] law = ...): each contact dispatched to its wall's law
// (a.law_of_wall), the constants and histories at the largest strides of those laws.
template <int D, bool Multi>
GRAINFLOW_INLINE int wall_forces_mixed_body(const WallForceArgs<D>& a, const ContactParams* laws, std::size_t b,
                                            std::size_t e) {
  return wall_loop<D, Multi>(
      a, laws, b, e, [&](int m, std::size_t i, std::size_t c, const ContactParams& law, WallSums<D>& sum) {
        with_law(static_cast<LawKind>(a.law_of_wall[a.wall_id[m]]), [&](auto l) {
          wall_contact<decltype(l), D>(a, law, m, i, c, a.constant_stride, a.history_stride, sum);
        });
      });
}

template <int D>
GRAINFLOW_INLINE bool correct_body(const CorrectArgs<D>& a, std::size_t b, std::size_t e);

#if GRAINFLOW_LANES_PACK4
// lanes::Pack4 p's four per-particle values spread over the D packs that hold those particles'
// D components each (lane l of pack q: particle (4 q + l) / D).
template <int D>
GRAINFLOW_INLINE void spread(lanes::Pack4 p, lanes::Pack4 out[D]) {
  if constexpr (D == 1) {
    out[0] = p;
  } else if constexpr (D == 2) {
    out[0] = __builtin_shufflevector(p, p, 0, 0, 1, 1);
    out[1] = __builtin_shufflevector(p, p, 2, 2, 3, 3);
  } else {
    out[0] = __builtin_shufflevector(p, p, 0, 0, 0, 1);
    out[1] = __builtin_shufflevector(p, p, 1, 1, 2, 2);
    out[2] = __builtin_shufflevector(p, p, 2, 3, 3, 3);
  }
}

// correct_body's velocity Verlet with direct sums (U summed by the forces: every fused step's
// case), four particles per pass (AVX2): their D (and rot_dofs) components are D consecutive
// packs of the flat arrays, each lane doing correct_body's operations on its component in its
// order, with the per-particle factors spread to match, so the same bits; the finite test as
// |value| <= DBL_MAX (false for NaN and infinities). The rest (fewer than four) by correct_body.
template <int D>
GRAINFLOW_INLINE bool correct_verlet_direct_packed(const CorrectArgs<D>& a, std::size_t b, std::size_t e) {
  using lanes::Pack4;
  constexpr int RD = R<D>;
  constexpr double max_finite = std::numeric_limits<double>::max();
  const double h = 0.5 * a.dt;
  Pack4 g[D];
  for (int q = 0; q < D; ++q)
    for (int l = 0; l < 4; ++l) g[q][l] = a.g[(4 * q + l) % D];
  // (Explicit loads and stores: no restrict pointers needed.)
  const double *uf = a.u_f, *ut = a.u_t, *fw = a.f_wall, *tw = a.tau_wall, *x = a.s.x;
  double *pf = a.pf, *pt = a.pt, *v = a.s.v, *acc = a.s.d2, *w = a.s.w, *alpha = a.s.q2;
  using lanes::load4;
  using lanes::store4;
  const Pack4 top = lanes::splat<Pack4>(max_finite), bottom = lanes::splat<Pack4>(-max_finite);
  const auto finite = [&](Pack4 o) GRAINFLOW_INLINE_LAMBDA { return (o <= top) & (o >= bottom); };
  auto ok = finite(lanes::splat<Pack4>(0.0));
  std::size_t i = b;
  for (; i + 4 <= e; i += 4) {
    Pack4 m[D], mi[D], ji[RD];
    spread<D>(load4(a.mass + i), m);
    spread<D>(load4(a.inv_mass + i), mi);
    spread<RD>(load4(a.inv_inertia + i), ji);
    for (int q = 0; q < D; ++q) {
      const std::size_t k = D * i + 4 * static_cast<std::size_t>(q);
      const Pack4 f = ((load4(uf + k) + load4(pf + k)) + load4(fw + k)) + m[q] * g[q];
      store4(pf + k, f);
      const Pack4 an = f * mi[q];
      store4(acc + k, an);
      const Pack4 vn = load4(v + k) + an * h;
      store4(v + k, vn);
      ok &= finite(load4(x + k)) & finite(vn);
    }
    for (int q = 0; q < RD; ++q) {
      const std::size_t k = RD * i + 4 * static_cast<std::size_t>(q);
      const Pack4 t = (load4(ut + k) + load4(pt + k)) + load4(tw + k);
      store4(pt + k, t);
      const Pack4 an = t * ji[q];
      store4(alpha + k, an);
      const Pack4 wn = load4(w + k) + an * h;
      store4(w + k, wn);
      ok &= finite(wn);
    }
  }
  bool bad = !(ok[0] && ok[1] && ok[2] && ok[3]);
  if (i < e) bad |= correct_body<D>(a, i, e);
  return bad;
}
#endif

// U (the gather of the slots in which i is the higher id, ascending lower id; open slots add
// -0, which changes no sum), then contacts + walls + gravity, then the corrector.
template <int D>
GRAINFLOW_INLINE bool correct_body(const CorrectArgs<D>& a, std::size_t b, std::size_t e) {
  constexpr int RD = R<D>;
  const GearFactors g(a.dt);
  const double h = 0.5 * a.dt;
  double gv[D];
  for (int c = 0; c < D; ++c) gv[c] = a.g[c];
  const bool use_gear = a.gear, use_gather = a.slot_f != nullptr, use_direct = a.u_f != nullptr;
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
    double f[D], t[RD];
    for (int c = 0; c < D; ++c) f[c] = pf[D * i + c];
    for (int c = 0; c < RD; ++c) t[c] = pt[RD * i + c];
    if (use_gather) {
      double u[D] = {}, ut[RD] = {};
      for (std::uint32_t s = in_row[i]; s < in_row[i + 1]; ++s) {
        const std::uint32_t k = in_slot[s];
        for (int c = 0; c < D; ++c) u[c] += -slot_f[D * k + c];
        for (int c = 0; c < RD; ++c) ut[c] += slot_t[RD * k + c];
      }
      for (int c = 0; c < D; ++c) f[c] = u[c] + f[c];
      for (int c = 0; c < RD; ++c) t[c] = ut[c] + t[c];
    } else if (use_direct) {
      for (int c = 0; c < D; ++c) f[c] = a.u_f[D * i + c] + f[c];
      for (int c = 0; c < RD; ++c) t[c] = a.u_t[RD * i + c] + t[c];
    }
    for (int c = 0; c < D; ++c) f[c] = (f[c] + fw[D * i + c]) + mass[i] * gv[c];
    for (int c = 0; c < RD; ++c) t[c] = t[c] + tw[RD * i + c];
    for (int c = 0; c < D; ++c) pf[D * i + c] = f[c];
    for (int c = 0; c < RD; ++c) pt[RD * i + c] = t[c];
    if (use_gear) {
      for (int c = 0; c < D; ++c) {
        const std::size_t k = D * i + c;
        gear_correct_one(x[k], v[k], d2[k], d3[k], d4[k], d5[k], f[c] * im[i], g);
      }
      for (int c = 0; c < RD; ++c) {
        const std::size_t k = RD * i + c;
        gear_correct_one(q[k], w[k], q2[k], q3[k], q4[k], q5[k], t[c] * ii[i], g);
      }
    } else {
      for (int c = 0; c < D; ++c) verlet_correct_one(v[D * i + c], d2[D * i + c], f[c] * im[i], h);
      for (int c = 0; c < RD; ++c) verlet_correct_one(w[RD * i + c], q2[RD * i + c], t[c] * ii[i], h);
    }
    bool finite = true;
    for (int c = 0; c < D; ++c) finite = finite && std::isfinite(x[D * i + c]);
    for (int c = 0; c < D; ++c) finite = finite && std::isfinite(v[D * i + c]);
    for (int c = 0; c < RD; ++c) finite = finite && std::isfinite(w[RD * i + c]);
    bad |= !finite;
  }
  return bad;
}

// 3D: q <- dq(w dt) q, the rotation by the angle |w| dt about w (the step's corrected angular
// velocity), then normalised. Reads w only: the dynamics never see it. dq = (cos h, sin(h)/h *
// (dt/2) w) with h = |w| dt / 2; for h <= 1/16 (a turn of 1/8 rad per step: every granular run)
// cos h and sin(h)/h are their Taylor polynomials in h^2 to h^8, exact to the last bit or one
// ulp (the next terms are below 1e-19), in plain multiplications and additions: no libm call,
// whose result may depend on the CPU's variant of it (glibc picks __sincos_fma where FMA exists),
// no root and no division. Larger turns take std::cos and std::sin. T: one particle (double) or
// four (Pack4, the same operations per lane); a particle at rest keeps its q.
template <class T>
struct Turn {
  T c, sn;  // cos h and sin(h) / |w|
};
template <class T>
GRAINFLOW_INLINE Turn<T> turn_polynomial(T h2, double half_dt) {
  const T c = 1.0 + h2 * (-1.0 / 2.0 + h2 * (1.0 / 24.0 + h2 * (-1.0 / 720.0 + h2 * (1.0 / 40320.0))));
  const T sn = (1.0 + h2 * (-1.0 / 6.0 + h2 * (1.0 / 120.0 + h2 * (-1.0 / 5040.0 + h2 * (1.0 / 362880.0))))) * half_dt;
  return {c, sn};
}
template <class T>
GRAINFLOW_INLINE void turn_quaternion(const Turn<T>& t, const T w[3], T q[4]) {
  const T rw = t.c, rx = t.sn * w[0], ry = t.sn * w[1], rz = t.sn * w[2];
  const T qw = q[0], qx = q[1], qy = q[2], qz = q[3];
  const T nw = rw * qw - rx * qx - ry * qy - rz * qz;
  const T nx = rw * qx + rx * qw + ry * qz - rz * qy;
  const T ny = rw * qy - rx * qz + ry * qw + rz * qx;
  const T nz = rw * qz + rx * qy - ry * qx + rz * qw;
  const T inv = 1.0 / lanes::sqrt(nw * nw + nx * nx + ny * ny + nz * nz);
  q[0] = nw * inv;
  q[1] = nx * inv;
  q[2] = ny * inv;
  q[3] = nz * inv;
}
GRAINFLOW_INLINE void orient_one(double* q, const double* w, double dt) {
  const double half_dt = 0.5 * dt;
  const double w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
  if (!(w2 > 0)) return;
  const double h2 = half_dt * half_dt * w2;
  Turn<double> t;
  if (h2 <= 1.0 / 256.0) {
    t = turn_polynomial<double>(h2, half_dt);
  } else {
    const double wn = std::sqrt(w2), h = half_dt * wn;
    t = {std::cos(h), std::sin(h) / wn};
  }
  turn_quaternion<double>(t, w, q);
}
GRAINFLOW_INLINE void orient_body(double* __restrict q, const double* __restrict w, std::size_t b, std::size_t e,
                                  double dt) {
  for (std::size_t i = b; i < e; ++i) orient_one(q + 4 * i, w + 3 * i, dt);
}
#if GRAINFLOW_LANES_PACK4
// Four particles at once; a group with a fast turn (h^2 > 1/256 in some lane) goes one by one.
GRAINFLOW_INLINE void orient_packed(double* __restrict q, const double* __restrict w, std::size_t b, std::size_t e,
                                    double dt) {
  using lanes::Pack4;
  const double half_dt = 0.5 * dt;
  std::size_t i = b;
  for (; i + 4 <= e; i += 4) {
    // (A 4 x 4 transpose through memory: built lane by lane, GCC 12 under LTO warns, wrongly,
    // that the packs may be used uninitialized.)
    alignas(32) double tw[3][4], tq[4][4];
    for (int l = 0; l < 4; ++l) {
      for (int c = 0; c < 3; ++c) tw[c][l] = w[3 * (i + static_cast<std::size_t>(l)) + static_cast<std::size_t>(c)];
      for (int c = 0; c < 4; ++c) tq[c][l] = q[4 * (i + static_cast<std::size_t>(l)) + static_cast<std::size_t>(c)];
    }
    Pack4 wl[3], ql[4];
    __builtin_memcpy(wl, tw, sizeof wl);
    __builtin_memcpy(ql, tq, sizeof ql);
    const Pack4 w2 = wl[0] * wl[0] + wl[1] * wl[1] + wl[2] * wl[2];
    const Pack4 h2 = half_dt * half_dt * w2;
    if (lanes::any(h2 > 1.0 / 256.0)) {  // (NaN spins: the comparison is false, as in orient_one)
      for (std::size_t l = i; l < i + 4; ++l) orient_one(q + 4 * l, w + 3 * l, dt);
      continue;
    }
    Pack4 qn[4] = {ql[0], ql[1], ql[2], ql[3]};
    turn_quaternion<Pack4>(turn_polynomial<Pack4>(h2, half_dt), wl, qn);
    const lanes::Mask<Pack4> turns = w2 > 0.0;  // the others keep their q, as in orient_one
    for (int c = 0; c < 4; ++c) {
      const Pack4 out = lanes::select(turns, qn[c], ql[c]);
      for (int l = 0; l < 4; ++l) q[4 * (i + static_cast<std::size_t>(l)) + static_cast<std::size_t>(c)] = out[l];
    }
  }
  for (; i < e; ++i) orient_one(q + 4 * i, w + 3 * i, dt);
}
#endif

#if GRAINFLOW_LANES_PACK4
// predict_body's displacement box of particles [b, b + 4 n), four per pass (AVX2): the D packs
// of four particles' flat components turned into one pack per component, each lane doing
// predict_body's operations for its particle, then the lanes folded into the box with the same
// operations. Only the order in which particles meet the box differs, which can change just the
// sign of a zero bound (as the blocks of several threads already do); NaN propagates as there.
// Returns the first particle not done.
template <int D>
GRAINFLOW_INLINE std::size_t displacement_box_packed(const double* x, const double* r, std::size_t b, std::size_t e,
                                                     double* box) {
  using lanes::Pack4;
  if (e - b < 4) return b;
  using lanes::load4;
  Pack4 lo[D], hi[D], d2 = lanes::splat<Pack4>(box[2 * D]);
  for (int c = 0; c < D; ++c) {
    lo[c] = lanes::splat<Pack4>(box[2 * c]);
    hi[c] = lanes::splat<Pack4>(box[2 * c + 1]);
  }
  std::size_t i = b;
  for (; i + 4 <= e; i += 4) {
    Pack4 f[D], d[D];  // flat displacements, then one pack per component
    for (int q = 0; q < D; ++q) f[q] = load4(x + D * i + 4 * q) - load4(r + D * i + 4 * q);
    if constexpr (D == 2) {
      d[0] = __builtin_shufflevector(f[0], f[1], 0, 2, 4, 6);
      d[1] = __builtin_shufflevector(f[0], f[1], 1, 3, 5, 7);
    } else {
      d[0] = __builtin_shufflevector(__builtin_shufflevector(f[0], f[1], 0, 3, 6, 7), f[2], 0, 1, 2, 5);
      d[1] = __builtin_shufflevector(__builtin_shufflevector(f[0], f[1], 1, 4, 7, 7), f[2], 0, 1, 2, 6);
      d[2] = __builtin_shufflevector(__builtin_shufflevector(f[0], f[1], 2, 5, 5, 5), f[2], 0, 1, 4, 7);
    }
    Pack4 sq = d[0] * d[0];
    for (int c = 1; c < D; ++c) sq += d[c] * d[c];
    d2 = d2 < sq ? sq : d2;  // std::max(d2, s)
    for (int c = 0; c < D; ++c) {
      lo[c] = d[c] < lo[c] ? d[c] : (d[c] == d[c] ? lo[c] : d[c]);
      hi[c] = d[c] > hi[c] ? d[c] : (d[c] == d[c] ? hi[c] : d[c]);
    }
  }
  for (int l = 0; l < 4; ++l) {
    box[2 * D] = std::max(box[2 * D], d2[l]);
    for (int c = 0; c < D; ++c) {
      double& bl = box[2 * c];
      double& bh = box[2 * c + 1];
      bl = lo[c][l] < bl ? lo[c][l] : (lo[c][l] == lo[c][l] ? bl : lo[c][l]);
      bh = hi[c][l] > bh ? hi[c][l] : (hi[c][l] == hi[c][l] ? bh : hi[c][l]);
    }
  }
  return i;
}
#endif

// Packed: the displacement box four particles per pass (displacement_box_packed; AVX2 only).
template <int D, bool Packed = false>
GRAINFLOW_INLINE void predict_body(const PredictArgs& a, std::size_t b, std::size_t e, double* box) {
  constexpr int RD = R<D>;
  const std::size_t m = e - b, o = D * b, orot = RD * b;
  const StateArrays& st = a.s;
  if (a.gear) {
    const GearFactors g(a.dt);
    gear_predict_flat(st.x + o, st.v + o, st.d2 + o, st.d3 + o, st.d4 + o, st.d5 + o, D * m, g);
    gear_predict_flat(st.q + orot, st.w + orot, st.q2 + orot, st.q3 + orot, st.q4 + orot, st.q5 + orot, RD * m, g);
  } else {
    verlet_predict_flat(st.x + o, st.v + o, st.d2 + o, D * m, a.dt);
    verlet_predict_flat(st.q + orot, st.w + orot, st.q2 + orot, RD * m, a.dt);
  }
  if (!a.x_ref) return;
  const double* __restrict x = st.x;
  const double* __restrict r = a.x_ref;
#if GRAINFLOW_LANES_PACK4
  if constexpr (Packed) b = displacement_box_packed<D>(x, r, b, e, box);
#endif
  // A non-finite displacement makes the box non-finite (so the neighbour check rebuilds): the
  // comparisons are written so that NaN propagates instead of being skipped.
  double lo[D], hi[D], d2 = box[2 * D];
  for (int c = 0; c < D; ++c) {
    lo[c] = box[2 * c];
    hi[c] = box[2 * c + 1];
  }
  for (std::size_t i = b; i < e; ++i) {
    double d[D];
    for (int c = 0; c < D; ++c) d[c] = x[D * i + c] - r[D * i + c];
    double s = d[0] * d[0];
    for (int c = 1; c < D; ++c) s += d[c] * d[c];
    d2 = std::max(d2, s);
    for (int c = 0; c < D; ++c) {
      lo[c] = d[c] < lo[c] ? d[c] : (d[c] == d[c] ? lo[c] : d[c]);
      hi[c] = d[c] > hi[c] ? d[c] : (d[c] == d[c] ? hi[c] : d[c]);
    }
  }
  for (int c = 0; c < D; ++c) {
    box[2 * c] = lo[c];
    box[2 * c + 1] = hi[c];
  }
  box[2 * D] = d2;
}

}  // namespace grainflow::kernels

#pragma GCC diagnostic pop
