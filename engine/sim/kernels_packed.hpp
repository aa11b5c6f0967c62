// The packed pair kernel's body (see kernels_impl.hpp), included twice by kernels_impl.hpp:
// as slot_forces_packed, and as slot_forces_packed_wide under `#pragma GCC target` for AVX-512
// (its lambdas then compile for AVX-512 too, which a lambda inside an AVX2 function cannot).
// No include guard, on purpose; GRAINFLOW_PACKED_KERNEL names the function.
// NOLINT(llvm-header-guard)

// Slots mode, four contacts at once (AVX2; a law written for any lanes type, one material, on a
// step that writes no contact state and no budget: every fused step of a run without the
// energy budget). Bit for bit what slot_forces_body does (tests/parallel/test_backends.cpp):
// - The candidates are tested one by one without a branch or a root: clearly apart (d2 above
//   reach^2 (1 + 2^-50), as in slot_forces_body) or clearly touching (below reach^2 (1 - 2^-49):
//   rounded, that is below reach^2 (1 - 2^-51), so the rounded root is below reach); only the
//   rare candidate in between takes the root and slot_forces_body's test, root < reach.
// - The touching ones queue up (slot and row), the open ones too (slot: written as
//   slot_forces_body writes an open slot), and the queue is evaluated four lanes at a time:
//   each lane takes the separation the test computed (x_i - x_j per component, as
//   slot_forces_body computes it), its distance with slot_forces_body's operations, and runs the
//   law's own evaluate, so it does what slot_forces_body does for that contact.
// - The row sums L then add each row's contacts in slot order, from +0, as slot_forces_body's:
//   taken from the lanes as the queue is evaluated (a crossing's from what the test stored), so
//   that no contact's force and torque go through a store and a load in between.
// Why: one contact is a chain of dependent roots and divisions (about 100 cycles) that the next
// contact cannot overlap; four in the lanes of one register share the chain.
// Tiled (a.cross_f set): a crossing (partner at or beyond e) joins the queue with the force and
// torque cross_forces stored, for L in slot order, but is not evaluated (qe lists those that are).
// Wide (AVX-512): the candidates are tested eight slots at a time across rows (gathered, the
// same operations per lane, the queue written by compress), in tiled steps too, where a lane
// whose partner is a crossing is queued with its stored results instead of being tested. (A
// wide test one row at a time had made tiled steps 12-17 % slower at 2 threads; across rows
// they are 5 % faster on the 10^4 bed, 23 % on the 10^5.)
template <class Law, int D, bool Tiled = false, bool Wide = false>
GRAINFLOW_INLINE bool GRAINFLOW_PACKED_KERNEL(const SlotForceArgs<D>& a, const typename Law::Params* table,
                                              std::size_t b, std::size_t e) {
  using lanes::Pack4;
  using H4 = typename RecordsOf<Law, D, Pack4>::history;
  using C4 = typename RecordsOf<Law, D, Pack4>::constants;
  constexpr int RD = R<D>;
  constexpr std::size_t hs = sizeof(History<Law, D>) / sizeof(double);
  constexpr std::size_t cs = sizeof(typename Law::PairConstants) / sizeof(double);
  static_assert(sizeof(H4) == hs * sizeof(Pack4) && sizeof(C4) == cs * sizeof(Pack4));
  const double* __restrict x = a.x;
  const double* __restrict v = a.v;
  const double* __restrict w = a.w;
  const double* __restrict r = a.r;
  const std::uint32_t* __restrict row = a.row;
  const std::uint32_t* __restrict partner = a.partner;
  const double* __restrict constants = a.constants;
  const double* h_old = a.h_old;  // (no restrict: h_new is h_old, the history is updated in place)
  double* h_new = a.out.h_new;
  double* __restrict force = a.force;
  double* __restrict tau_hi = a.tau_hi;
  double* __restrict u_f = a.u_f;
  double* __restrict u_t = a.u_t;
  const bool direct = u_f != nullptr;
  std::uint8_t* __restrict active = a.active;
  double* __restrict pf = a.pf;
  double* __restrict pt = a.pt;
  const typename Law::Params law = table[0];
  const double h = a.dt, overlap_limit = a.max_overlap;
  const double* __restrict cross_f = a.cross_f;
  const double* __restrict cross_tlo = a.cross_tlo;
  std::size_t cx = a.cross_at;
  if (b >= e) return false;
  std::fill(pf + D * b, pf + D * e, 0.0);
  std::fill(pt + RD * b, pt + RD * e, 0.0);
  lanes::Mask<Pack4> bad4{};
  // The queue of touching contacts: slot and row; then the force and torque on the row. The
  // open ones: slot. Together at most cap candidates between two evaluations.
  constexpr int cap = 64;
  // (+8: the wide test stores eight entries wherever the queue ends)
  std::uint32_t qk[cap + 8], qi[cap + 8], qo[cap + 8];
  int qe[Tiled ? cap + 8 : 1];  // Tiled: the queue positions to evaluate (the others are crossings)
  double qf[D][cap], qt[RD][cap];
  // The separation x_lo - x_hi of each queued contact, as the test computed it (the same
  // subtraction the evaluation would redo); +4 for the tail's repeats, +8 for the wide test.
  double qd[D][cap + 8];
  // Wide: the partner and both radii of each queued contact, as the test loaded them.
  std::uint32_t qj[Wide ? cap + 8 : 1];
  double qrl[Wide ? cap + 8 : 1], qrh[Wide ? cap + 8 : 1];
  int n = 0, no = 0, ne = 0;
  auto flush = [&]() GRAINFLOW_INLINE_LAMBDA {
    const int evaluated = Tiled ? ne : n;
    // L, in slot order: each row's run of the queue summed in registers, straight from the
    // lanes (a crossing from the values the test stored); li is the row being summed, cq the
    // next queue position to add. pf / pt start at +0 and a row may span flushes.
    std::size_t li = n > 0 ? qi[0] : 0;
    double lf[D] = {}, lt[RD] = {};
    if (n > 0) {
      for (int c = 0; c < D; ++c) lf[c] = pf[D * li + c];
      for (int c = 0; c < RD; ++c) lt[c] = pt[RD * li + c];
    }
    auto to_row = [&](std::size_t i) GRAINFLOW_INLINE_LAMBDA {
      if (i == li) return;
      for (int c = 0; c < D; ++c) pf[D * li + c] = lf[c];
      for (int c = 0; c < RD; ++c) pt[RD * li + c] = lt[c];
      li = i;
      for (int c = 0; c < D; ++c) lf[c] = pf[D * li + c];
      for (int c = 0; c < RD; ++c) lt[c] = pt[RD * li + c];
    };
    int cq = 0;
    auto crossings_before = [&](int p) GRAINFLOW_INLINE_LAMBDA {
      for (; cq < p; ++cq) {
        to_row(qi[cq]);
        for (int c = 0; c < D; ++c) lf[c] += qf[c][cq];
        for (int c = 0; c < RD; ++c) lt[c] += qt[c][cq];
      }
    };
    if constexpr (!Tiled)
      if (n > 0)  // a short tail repeats its last contact: its lanes read these
        for (int q = n; q < n + 3; ++q) {
          for (int c = 0; c < D; ++c) qd[c][q] = qd[c][n - 1];
          if constexpr (Wide) {
            qrl[q] = qrl[n - 1];
            qrh[q] = qrh[n - 1];
          }
        }
    for (int s = 0; s < evaluated; s += 4) {
      const int m = std::min(4, evaluated - s);
      std::size_t lo[4], hi[4], k[4];
      int pos[4];
      for (int q = 0; q < 4; ++q) {
        const int l = s + std::min(q, m - 1);  // a short tail repeats its last contact
        pos[q] = Tiled ? qe[l] : l;
        k[q] = qk[pos[q]];
        lo[q] = qi[pos[q]];
        if constexpr (Wide)
          hi[q] = qj[pos[q]];
        else
          hi[q] = partner[k[q]];
      }
      auto at = [&](const double* base, const std::size_t idx[4], std::size_t stride, std::size_t c)
                    GRAINFLOW_INLINE_LAMBDA {
                      return Pack4{base[stride * idx[0] + c], base[stride * idx[1] + c], base[stride * idx[2] + c],
                                   base[stride * idx[3] + c]};
                    };
      Pack4 d[D], vl[D], vh[D], wl[RD], wh[RD];
      const std::size_t qpos[4] = {std::size_t(pos[0]), std::size_t(pos[1]), std::size_t(pos[2]), std::size_t(pos[3])};
      for (int c = 0; c < D; ++c) {
        if constexpr (Tiled)
          d[c] = at(qd[c], qpos, 1, 0);
        else
          d[c] = lanes::load4(qd[c] + s);
        vl[c] = at(v, lo, D, c);
        vh[c] = at(v, hi, D, c);
      }
      for (int c = 0; c < RD; ++c) {
        wl[c] = at(w, lo, RD, c);
        wh[c] = at(w, hi, RD, c);
      }
      Pack4 d2 = d[0] * d[0];
      for (int c = 1; c < D; ++c) d2 += d[c] * d[c];
      const Pack4 dist = lanes::sqrt(d2);
      Pack4 rl, rh;
      if constexpr (Wide && !Tiled) {
        rl = lanes::load4(qrl + s);
        rh = lanes::load4(qrh + s);
      } else if constexpr (Wide) {
        rl = at(qrl, qpos, 1, 0);
        rh = at(qrh, qpos, 1, 0);
      } else {
        rl = at(r, lo, 1, 0);
        rh = at(r, hi, 1, 0);
      }
      bad4 |= (rl + rh) - dist > overlap_limit * lanes::select(rh < rl, rh, rl);
      H4 old, next;
      C4 pc;
      Pack4* oldv = reinterpret_cast<Pack4*>(&old);
      Pack4* pcv = reinterpret_cast<Pack4*>(&pc);
      for (std::size_t c = 0; c < hs; ++c) oldv[c] = at(h_old, k, hs, c);
      for (std::size_t c = 0; c < cs; ++c) pcv[c] = at(constants, k, cs, c);
      const PairEval<D, Pack4> pe = pair_core<Law, D, Pack4>(law, pc, d, dist, rl, rh, vl, vh, wl, wh, old, next, h);
      const Pack4* nextv = reinterpret_cast<const Pack4*>(&next);
      for (int q = 0; q < m; ++q) {
        const std::size_t kq = k[q];
        if constexpr (Tiled) crossings_before(pos[q]);
        to_row(lo[q]);
        for (int c = 0; c < D; ++c) lf[c] += pe.c.f[c][q];
        for (int c = 0; c < RD; ++c) lt[c] += pe.tau_lo[c][q];
        cq = pos[q] + 1;
        if (direct) {  // (in slot order: each particle's U in ascending lower id)
          for (int c = 0; c < D; ++c) u_f[D * hi[q] + c] += -pe.c.f[c][q];
          for (int c = 0; c < RD; ++c) u_t[RD * hi[q] + c] += pe.tau_hi[c][q];
        } else {
          for (int c = 0; c < D; ++c) force[D * kq + c] = pe.c.f[c][q];
          for (int c = 0; c < RD; ++c) tau_hi[RD * kq + c] = pe.tau_hi[c][q];
        }
        for (std::size_t c = 0; c < hs; ++c) h_new[hs * kq + c] = nextv[c][q];
      }
    }
    if constexpr (Tiled) crossings_before(n);
    if (n > 0) {
      for (int c = 0; c < D; ++c) pf[D * li + c] = lf[c];
      for (int c = 0; c < RD; ++c) pt[RD * li + c] = lt[c];
    }
    for (int q = 0; q < no; ++q) {  // the open slots, as slot_forces_body writes them
      const std::size_t ko = qo[q];
      if (!direct) {
        for (int c = 0; c < D; ++c) force[D * ko + c] = 0.0;
        for (int c = 0; c < RD; ++c) tau_hi[RD * ko + c] = -0.0;
      }
      for (std::size_t c = 0; c < hs; ++c) h_new[hs * ko + c] = 0.0;
    }
    n = no = ne = 0;
  };
  // The candidates of row i from slot ka to kb (the queue has room for all of them): a tight
  // loop with nothing else inside, so its pointers stay in registers.
  auto test = [&](std::size_t i, std::uint32_t ka, std::uint32_t kb) GRAINFLOW_INLINE_LAMBDA {
    double xi[D];
    for (int c = 0; c < D; ++c) xi[c] = x[D * i + c];
    const double ri = r[i];
    int m = n, mo = no, me = ne;
    for (std::uint32_t k = ka; k < kb; ++k) {
      const std::uint32_t j = partner[k];
      if constexpr (Tiled) {
        if (j >= e) [[unlikely]] {  // a crossing: its stored results, for L in slot order
          for (int c = 0; c < D; ++c) qf[c][m] = cross_f[D * cx + c];
          for (int c = 0; c < RD; ++c) qt[c][m] = cross_tlo[RD * cx + c];
          ++cx;
          qi[m] = static_cast<std::uint32_t>(i);
          ++m;
          continue;
        }
        qe[me] = m;
      }
      double d[D];
      for (int c = 0; c < D; ++c) qd[c][m] = d[c] = xi[c] - x[D * j + c];
      const double reach = ri + r[j];
      double d2 = d[0] * d[0];
      for (int c = 1; c < D; ++c) d2 += d[c] * d[c];
      const double r2 = reach * reach;
      const bool far = d2 > r2 * (1.0 + 0x1p-50), near = d2 < r2 * (1.0 - 0x1p-49);
      bool touching = near;
      if (!(far | near)) [[unlikely]]
        touching = std::sqrt(d2) < reach;
      active[k] = touching;
      qk[m] = k;
      qi[m] = static_cast<std::uint32_t>(i);
      qo[mo] = k;
      m += touching;
      mo += !touching;
      if constexpr (Tiled) me += touching;
    }
    n = m;
    no = mo;
    if constexpr (Tiled) ne = me;
  };
#if GRAINFLOW_AVX512_KERNELS
  // The wide test (Wide only): eight consecutive slots per pass wherever their rows end (with
  // about four candidates a row, a pass per row left half of the lanes empty; testing across
  // rows made the 3D bed's forces 20 % cheaper). Each lane's row, i plus the row starts at or
  // below its slot (at most eight rows per pass), picks x_i and r_i from those rows' contiguous
  // values; then each lane does test's operations in test's order (d = x_i - x_j per
  // component, ((d0 d0 + d1 d1) + d2 d2), reach = r_i + r_j, the same two bounds), so it gives
  // test's answer, and the queue gets the same entries in the same order (compress keeps the
  // lanes' order). Tiled: a crossing lane takes its queue position (the rank among the queued
  // lanes) with cross_forces' stored results, as test's crossing does, and is not evaluated.
  auto test_rows = [&](std::size_t& i, std::uint32_t& k, std::uint32_t kend) GRAINFLOW_INLINE_LAMBDA_AVX512 {
    const __m512d above = _mm512_set1_pd(1.0 + 0x1p-50), below = _mm512_set1_pd(1.0 - 0x1p-49);
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m128i one = _mm_set1_epi8(1);
    while (k < kend && n + no < cap) {
      while (row[i + 1] <= k) ++i;
      unsigned left = std::min<unsigned>(kend - k, static_cast<unsigned>(cap - n - no));
      left = std::min(left, 8u);
      const __m256i slots = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(k)), iota);
      __m256i off = _mm256_setzero_si256();
      for (std::size_t t = 1; i + t <= e && row[i + t] < k + left; ++t) {
        if (t == 8) {  // lanes from row i + 8 on: the next pass
          left = row[i + 8] - k;
          break;
        }
        const __mmask8 past =
            _mm256_cmp_epu32_mask(slots, _mm256_set1_epi32(static_cast<int>(row[i + t])), _MM_CMPINT_NLT);
        off = _mm256_sub_epi32(off, _mm256_movm_epi32(past));
      }
      const __mmask8 valid = left >= 8 ? __mmask8(0xff) : __mmask8((1u << left) - 1u);
      // The rows i .. i + 7 (those below e): x and r, and each lane's own.
      const std::size_t rows_here = std::min<std::size_t>(8, e - i);
      __m512d win[D];
      for (int wv = 0; wv < D; ++wv) {
        const long rem = static_cast<long>(D * rows_here) - 8 * wv;
        const __mmask8 mk = rem >= 8 ? __mmask8(0xff) : rem <= 0 ? __mmask8(0) : __mmask8((1u << rem) - 1u);
        win[wv] = _mm512_maskz_loadu_pd(mk, x + D * i + 8 * wv);
      }
      const __m512i off64 = _mm512_maskz_cvtepu32_epi64(0xff, off);
      __m512d xi[D];
      for (int c = 0; c < D; ++c) {
        const __m512i idx = _mm512_add_epi64(_mm512_mullo_epi64(off64, _mm512_set1_epi64(D)), _mm512_set1_epi64(c));
        const __m512d first = _mm512_permutex2var_pd(win[0], idx, win[1]);
        if constexpr (D == 3)
          xi[c] = _mm512_mask_permutexvar_pd(first, _mm512_cmpge_epu64_mask(idx, _mm512_set1_epi64(16)), idx, win[2]);
        else
          xi[c] = first;
      }
      const __mmask8 rmask = rows_here >= 8 ? __mmask8(0xff) : __mmask8((1u << rows_here) - 1u);
      const __m512d ri = _mm512_maskz_permutexvar_pd(0xff, off64, _mm512_maskz_loadu_pd(rmask, r + i));
      const __m256i j = _mm256_maskz_loadu_epi32(valid, partner + k);
      // Tiled: a crossing (partner at or beyond e) is queued with its stored results, not tested.
      const __mmask8 cross =
          Tiled ? _mm256_mask_cmp_epu32_mask(valid, j, _mm256_set1_epi32(static_cast<int>(e)), _MM_CMPINT_NLT) : 0;
      const __mmask8 tested = valid & ~cross;
      const __m512i j64 = _mm512_maskz_cvtepu32_epi64(0xff, j);
      const __m512d rj = _mm512_mask_i64gather_pd(_mm512_setzero_pd(), tested, j64, r, 8);
      const __m512i jd = D == 3 ? _mm512_add_epi64(j64, _mm512_add_epi64(j64, j64)) : _mm512_add_epi64(j64, j64);
      __m512d dc[D];
      for (int c = 0; c < D; ++c)
        dc[c] = _mm512_sub_pd(xi[c], _mm512_mask_i64gather_pd(_mm512_setzero_pd(), tested, jd, x + c, 8));
      __m512d d2 = _mm512_mul_pd(dc[0], dc[0]);
      for (int c = 1; c < D; ++c) d2 = _mm512_add_pd(d2, _mm512_mul_pd(dc[c], dc[c]));
      const __m512d reach = _mm512_add_pd(ri, rj);
      const __m512d r2 = _mm512_mul_pd(reach, reach);
      const __mmask8 far = _mm512_mask_cmp_pd_mask(tested, d2, _mm512_mul_pd(r2, above), _CMP_GT_OQ);
      __mmask8 touching = _mm512_mask_cmp_pd_mask(tested, d2, _mm512_mul_pd(r2, below), _CMP_LT_OQ);
      const __mmask8 between = tested & ~(far | touching);
      if (between) [[unlikely]]
        touching |= _mm512_mask_cmp_pd_mask(between, _mm512_maskz_sqrt_pd(between, d2), reach, _CMP_LT_OQ);
      const __mmask8 open = tested & ~touching;
      const __mmask8 queued = touching | cross;  // in lane (slot) order
      _mm_mask_storeu_epi8(active + k, tested, _mm_maskz_mov_epi8(touching, one));
      const __m256i lane_row = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(i)), off);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(qk + n), _mm256_maskz_compress_epi32(queued, slots));
      for (int c = 0; c < D; ++c) _mm512_storeu_pd(qd[c] + n, _mm512_maskz_compress_pd(queued, dc[c]));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(qj + n), _mm256_maskz_compress_epi32(queued, j));
      _mm512_storeu_pd(qrl + n, _mm512_maskz_compress_pd(queued, ri));
      _mm512_storeu_pd(qrh + n, _mm512_maskz_compress_pd(queued, rj));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(qi + n), _mm256_maskz_compress_epi32(queued, lane_row));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(qo + no), _mm256_maskz_compress_epi32(open, slots));
      if constexpr (Tiled) {
        // Each queued lane's queue position; the touching ones are evaluated (qe), the
        // crossings take cross_forces' stored results, in slot order (cx).
        const __m256i at_q = _mm256_add_epi32(_mm256_set1_epi32(n), _mm256_maskz_expand_epi32(queued, iota));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(qe + ne), _mm256_maskz_compress_epi32(touching, at_q));
        if (cross) [[unlikely]] {
          alignas(32) int qpos[8];
          _mm256_store_si256(reinterpret_cast<__m256i*>(qpos), at_q);
          for (unsigned cm = cross; cm; cm &= cm - 1) {
            const int p = qpos[__builtin_ctz(cm)];
            for (int c = 0; c < D; ++c) qf[c][p] = cross_f[D * cx + c];
            for (int c = 0; c < RD; ++c) qt[c][p] = cross_tlo[RD * cx + c];
            ++cx;
          }
        }
        ne += __builtin_popcount(touching);
      }
      n += __builtin_popcount(queued);
      no += __builtin_popcount(open);
      k += left;
    }
  };
#endif
  std::size_t i = b;
  std::uint32_t k = row[b];
#if GRAINFLOW_AVX512_KERNELS
  if constexpr (Wide) {  // the slots of the block's rows, eight at a time, then the queue
    const std::uint32_t kend = row[e];
    while (k < kend) {
      test_rows(i, k, kend);
      flush();
    }
    return lanes::any(bad4);
  }
#endif
  while (i < e) {
    while (i < e && n + no < cap) {  // fill the queue, row by row (a long row in pieces)
      const std::uint32_t end = row[i + 1];
      const std::uint32_t stop = std::min<std::uint32_t>(end, k + static_cast<std::uint32_t>(cap - n - no));
      test(i, k, stop);
      k = stop;
      if (k == end) ++i;
    }
    flush();
  }
  return lanes::any(bad4);
}
