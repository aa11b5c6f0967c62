// History merge across neighbour rebuilds and the per-particle adjacency of a half list.
#include "engine/pair_list.hpp"

namespace grainflow {

void PairList::size_slots(bool energy, bool slot_results) {
  const std::size_t m = partner.size();
  active.assign(m, 0);
  sliding.assign(m, 0);
  spring_old.resize(m);
  spring_new.resize(m);
  gamma.resize(m);
  fn.resize(m);
  ft2.resize(m);
  if (slot_results) {
    force.resize(m);
    tau_hi.resize(m);
  }
  if (energy) {
    bud_dn.assign(m, 0.0);
    bud_ds.assign(m, 0.0);
    bud_ft.assign(m, V::Zero());
    bud_n.assign(m, V::Zero());
  }
}

void merge_history(const PairList& old_list, PairList& new_list, Executor& exec, std::size_t grain) {
  const std::size_t n = new_list.rows();
  const bool have_old = old_list.rows() == n;
  exec.for_blocks(n, grain, site_merge, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t k = new_list.row[i];
      const std::uint32_t k_end = new_list.row[i + 1];
      std::uint32_t o = have_old ? old_list.row[i] : 0;
      const std::uint32_t o_end = have_old ? old_list.row[i + 1] : 0;
      for (; k < k_end; ++k) {
        const std::uint32_t j = new_list.partner[k];
        while (o < o_end && old_list.partner[o] < j) ++o;
        new_list.spring_old[k] = (o < o_end && old_list.partner[o] == j) ? old_list.spring_old[o] : Vec<2>::Zero();
      }
    }
  });
}

void build_adjacency(PairList& list, Executor& exec, std::size_t grain, bool full) {
  const std::size_t n = list.rows();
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

}  // namespace grainflow
