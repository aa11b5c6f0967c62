// History merge across neighbour rebuilds and the per-particle adjacency of a half list.
#include "engine/core/pair_list.hpp"

#include <algorithm>

#include "engine/core/math.hpp"

namespace grainflow {

template <int D>
void PairListT<D>::size_slots(bool energy, bool slot_forces, bool slot_torques, bool contact_forces) {
  const std::size_t m = partner.size();
  active.assign(m, 0);
  sliding.assign(m, 0);
  history_old.resize(history_stride * m);
  if (double_buffered)
    history_new.resize(history_stride * m);
  else
    std::vector<double>().swap(history_new);
  constants.resize(constant_stride * m);
  if (contact_forces) {
    fn.resize(m);
    ft2.resize(m);
  } else {
    std::vector<double>().swap(fn);
    std::vector<double>().swap(ft2);
  }
  if (slot_forces)
    force.resize(m);
  else
    std::vector<V>().swap(force);
  if (slot_torques)
    tau_hi.resize(m);
  else
    std::vector<Spin<D>>().swap(tau_hi);
  if (energy) {
    bud_dn.assign(m, 0.0);
    bud_ds.assign(m, 0.0);
    bud_delta.assign(m, 0.0);
    bud_ft.assign(m, V::Zero());
    bud_n.assign(m, V::Zero());
    if (rolling_budget) bud_dr.assign(m, 0.0);
  }
}

template <int D>
void PairListT<D>::take_step_buffers(PairListT& from) {
  active.swap(from.active);
  sliding.swap(from.sliding);
  history_new.swap(from.history_new);
  constants.swap(from.constants);
  fn.swap(from.fn);
  ft2.swap(from.ft2);
  force.swap(from.force);
  tau_hi.swap(from.tau_hi);
  bud_dn.swap(from.bud_dn);
  bud_ds.swap(from.bud_ds);
  bud_delta.swap(from.bud_delta);
  bud_ft.swap(from.bud_ft);
  bud_n.swap(from.bud_n);
  bud_dr.swap(from.bud_dr);
  in_row.swap(from.in_row);
  in_slot.swap(from.in_slot);
  adj_row.swap(from.adj_row);
  adj_partner.swap(from.adj_partner);
  adj_slot.swap(from.adj_slot);
  adj_fill_.swap(from.adj_fill_);
}

namespace {

// The merge with the history length known at compile time (H > 0) or not (H = 0): a runtime
// length made every copy a memmove call (+33 % instructions in the merge, measured).
template <std::size_t H, int D>
void merge_rows(const PairListT<D>& old_list, PairListT<D>& new_list, Executor& exec, std::size_t grain,
                const Executor::Body* also) {
  const std::size_t n = new_list.rows();
  const std::size_t h = H ? H : new_list.history_stride;
  const bool have_old = old_list.rows() == n;
  exec.for_blocks(n, grain, site_merge, [&](std::size_t b, std::size_t e) {
    const double* __restrict from = old_list.history_old.data();
    double* __restrict to_all = new_list.history_old.data();
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t k = new_list.row[i];
      const std::uint32_t k_end = new_list.row[i + 1];
      std::uint32_t o = have_old ? old_list.row[i] : 0;
      const std::uint32_t o_end = have_old ? old_list.row[i + 1] : 0;
      for (; k < k_end; ++k) {
        const std::uint32_t j = new_list.partner[k];
        while (o < o_end && old_list.partner[o] < j) ++o;
        double* to = to_all + h * k;
        if (o < o_end && old_list.partner[o] == j) {
          for (std::size_t c = 0; c < h; ++c) to[c] = from[h * o + c];
        } else {
          for (std::size_t c = 0; c < h; ++c) to[c] = 0.0;
        }
      }
    }
    if (also) (*also)(b, e);
  });
}

}  // namespace

template <int D>
void merge_history(const PairListT<D>& old_list, PairListT<D>& new_list, Executor& exec, std::size_t grain,
                   const Executor::Body* also) {
  switch (new_list.history_stride) {
    case 2:
      return merge_rows<2>(old_list, new_list, exec, grain, also);
    case 3:
      return merge_rows<3>(old_list, new_list, exec, grain, also);
    default:
      return merge_rows<0>(old_list, new_list, exec, grain, also);
  }
}

template <int D>
void compact_history(PairListT<D>& from, PairListT<D>& into, Executor& exec, std::size_t grain) {
  const std::size_t n = from.rows();
  const std::size_t h = from.history_stride;
  into.history_stride = h;
  into.row.assign(n + 1, 0);
  const double* hist = from.history_old.data();
  const bool have = from.history_old.size() == h * from.slots();
  auto kept = [&](std::uint32_t k) { return !all_plus_zero(hist + h * k, h); };
  if (have)
    exec.for_blocks(n, grain, site_merge, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        std::uint32_t c = 0;
        for (std::uint32_t k = from.row[i]; k < from.row[i + 1]; ++k) c += kept(k) ? 1u : 0u;
        into.row[i + 1] = c;
      }
    });
  for (std::size_t i = 0; i < n; ++i) into.row[i + 1] += into.row[i];
  into.partner.resize(into.row[n]);
  into.history_old.resize(h * into.row[n]);
  if (have && into.row[n] > 0)
    exec.for_blocks(n, grain, site_merge, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        std::uint32_t at = into.row[i];
        for (std::uint32_t k = from.row[i]; k < from.row[i + 1]; ++k) {
          if (!kept(k)) continue;
          into.partner[at] = from.partner[k];
          for (std::size_t c = 0; c < h; ++c) into.history_old[h * at + c] = hist[h * k + c];
          ++at;
        }
      }
    });
  std::vector<std::uint32_t>().swap(from.row);
  std::vector<std::uint32_t>().swap(from.partner);
  std::vector<double>().swap(from.history_old);
}

template <int D>
void build_adjacency(PairListT<D>& list, Executor& exec, std::size_t grain, bool full, bool transpose) {
  const std::size_t n = list.rows();
  if (!transpose && !full) {
    std::vector<std::uint32_t>().swap(list.in_row);
    std::vector<std::uint32_t>().swap(list.in_slot);
    list.adj_row.clear();
    list.adj_partner.clear();
    list.adj_slot.clear();
    return;
  }
  // Transpose: scanning rows i ascending appends slot k to its partner's list, so every list
  // comes out in ascending lower id. Counted and filled serially: O(slots), at rebuilds only.
  list.in_row.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = list.row[i]; k < list.row[i + 1]; ++k) list.in_row[list.partner[k] + 1] += 1;
  for (std::size_t i = 0; i < n; ++i) list.in_row[i + 1] += list.in_row[i];
  list.in_slot.resize(list.in_row[n]);
  std::vector<std::uint32_t>& fill = list.adj_fill_scratch();
  fill.assign(list.in_row.begin(), list.in_row.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = list.row[i]; k < list.row[i + 1]; ++k) list.in_slot[fill[list.partner[k]]++] = k;
  if (!full) {
    list.adj_row.clear();
    list.adj_partner.clear();
    list.adj_slot.clear();
    return;
  }
  // Full adjacency: lower partners first (the transpose, with the row that holds each slot),
  // then the particle's own row.
  list.adj_row.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    list.adj_row[i + 1] = list.adj_row[i] + (list.in_row[i + 1] - list.in_row[i]) + (list.row[i + 1] - list.row[i]);
  const std::size_t total = list.adj_row[n];
  list.adj_partner.resize(total);
  list.adj_slot.resize(total);
  fill.assign(list.adj_row.begin(), list.adj_row.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = list.row[i]; k < list.row[i + 1]; ++k) {
      const std::uint32_t at = fill[list.partner[k]]++;
      list.adj_partner[at] = static_cast<std::uint32_t>(i);
      list.adj_slot[at] = k;
    }
  exec.for_blocks(n, grain, site_adjacency, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t at = fill[i];
      for (std::uint32_t k = list.row[i]; k < list.row[i + 1]; ++k, ++at) {
        list.adj_partner[at] = list.partner[k];
        list.adj_slot[at] = k;
      }
    }
  });
}

template struct PairListT<2>;
template struct PairListT<3>;
template void merge_history(const PairListT<2>&, PairListT<2>&, Executor&, std::size_t, const Executor::Body*);
template void merge_history(const PairListT<3>&, PairListT<3>&, Executor&, std::size_t, const Executor::Body*);
template void compact_history(PairListT<2>&, PairListT<2>&, Executor&, std::size_t);
template void compact_history(PairListT<3>&, PairListT<3>&, Executor&, std::size_t);
template void build_adjacency(PairListT<2>&, Executor&, std::size_t, bool, bool);
template void build_adjacency(PairListT<3>&, Executor&, std::size_t, bool, bool);

}  // namespace grainflow
