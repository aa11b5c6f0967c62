// Candidate pairs as a half CSR list (row i holds partners j > i, ascending) with the contact
// law's history of each pair, plus its transpose (for each particle the slots of the pairs in
// which it is the higher id, in ascending partner id) used to gather forces in a fixed order,
// and for the pair-twice force mode the full per-particle adjacency.
//
// The list knows nothing of the law: a slot's history is `history_stride` doubles (the law's
// History<D>), its cached pair constants `constant_stride` doubles (the law's PairConstants).
#pragma once

#include <cstdint>
#include <vector>

#include "engine/core/executor.hpp"
#include "engine/core/vec.hpp"

namespace grainflow {

template <int D>
struct PairListT {
  using V = Vec<D>;
  // Half list.
  std::vector<std::uint32_t> row;      // size n + 1
  std::vector<std::uint32_t> partner;  // size slots
  // Layout of the law's per-slot data (set once by the engine from the law).
  std::size_t history_stride = D;
  std::size_t constant_stride = 1;
  // Per slot: contact state of the current step and the law's history. The slots force mode
  // evaluates each slot once, in one block, reading its history before it writes it: it updates
  // history_old in place, and history_new stays empty (memory: 24 B per slot in 3D, 200 B per
  // sphere). The pair-twice mode evaluates a slot from both of its particles, possibly at once
  // in two blocks: it reads history_old and writes history_new (double_buffered), swapped after
  // each step.
  std::vector<std::uint8_t> active;              // written by detect
  std::vector<std::uint8_t> sliding;             // written by forces
  std::vector<double> history_old, history_new;  // history_stride per slot
  bool double_buffered = false;                  // set once by the engine (pair-twice mode)
  std::vector<double> constants;                 // constant_stride per slot (set at rebuild)
  std::vector<double> fn, ft2;                   // normal force and squared tangential force of the step
  // Per slot results of the slots force mode, for the higher id's gather: the force on the
  // lower id (+0 when not touching) and the torque on the higher id (-0 when not touching), so
  // that adding -force and tau_hi of an open slot leaves a sum bit-for-bit unchanged.
  std::vector<V> force;
  std::vector<Spin<D>> tau_hi;
  // Energy budget per slot (only when it is on): the dissipative part of the normal force
  // (fn minus the law's elastic part), the tangential force, the normal, and the change of the
  // law's stored tangential energy.
  std::vector<double> bud_dn, bud_ds, bud_delta;
  std::vector<V> bud_ft, bud_n;
  // A rolling law's dissipation of the step: -(couple . w_rel) dt minus the change of its
  // spring's energy (empty for laws that do not roll: rolling_budget false).
  std::vector<double> bud_dr;
  bool rolling_budget = false;
  // Transpose of the half list: slots whose partner is this particle, ascending lower id.
  std::vector<std::uint32_t> in_row, in_slot;
  // Full adjacency (pair-twice force mode only).
  std::vector<std::uint32_t> adj_row, adj_partner, adj_slot;

  std::size_t slots() const { return partner.size(); }
  std::vector<std::uint32_t>& adj_fill_scratch() { return adj_fill_; }
  std::size_t rows() const { return row.empty() ? 0 : row.size() - 1; }
  double* history(std::size_t k) { return history_old.data() + history_stride * k; }
  const double* history(std::size_t k) const { return history_old.data() + history_stride * k; }

  // Sizes the per-slot arrays after row/partner were filled; the slot forces (a frame's or the
  // gather's), the slot torques (the gather's), fn and ft2 (contact_forces) and the energy terms
  // only when used (memory: 10^6 grains must fit in 1 GiB).
  void size_slots(bool energy, bool slot_forces, bool slot_torques, bool contact_forces = true);

  // At a rebuild: takes the step's buffers (everything but row, partner and history_old, the
  // merge's input) from the list being replaced, so that their capacity lives in the current
  // list only and the spare keeps just what the next merge reads. The values are rewritten
  // before use (size_slots, the constants, the adjacency, the step), so no result changes.
  void take_step_buffers(PairListT& from);

 private:
  std::vector<std::uint32_t> adj_fill_;
};

using PairList = PairListT<2>;

// Copies history_old of pairs present in both lists (rows matched by particle, partners by a
// merge of the two ascending rows); new pairs start with a zero history. also (optional): more
// per-row work of the rebuild, called on each block of rows after its merge (one loop, not two).
template <int D>
void merge_history(const PairListT<D>& old_list, PairListT<D>& new_list, Executor& exec, std::size_t grain,
                   const Executor::Body* also = nullptr);

// The pairs of `from` whose history is not all +0 (the touching ones; an open slot's history is
// +0), with their histories, into `into` (row, partner, history_old); then frees from's row,
// partner and history_old. A merge from `into` gives what a merge from `from` gives, bit for bit
// (a pair it lacks starts at +0, as it had), and the list being replaced holds ~30 % of its
// slots while the new one is built (memory: 10^6 spheres, 160 MB less at the rebuild's peak).
template <int D>
void compact_history(PairListT<D>& from, PairListT<D>& into, Executor& exec, std::size_t grain);

// Fills in_row / in_slot from the half list (unless !transpose: then they are emptied), and
// adj_row / adj_partner / adj_slot when full (which needs the transpose).
template <int D>
void build_adjacency(PairListT<D>& list, Executor& exec, std::size_t grain, bool full, bool transpose = true);

}  // namespace grainflow
