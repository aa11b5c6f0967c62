// Candidate pairs as a half CSR list (row i holds partners j > i, ascending) with the
// tangential spring history of each pair, plus its transpose (for each particle the slots of
// the pairs in which it is the higher id, in ascending partner id) used to gather forces in a
// fixed order, and for the pair-twice force mode the full per-particle adjacency.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/executor.hpp"
#include "engine/vec.hpp"

namespace grainflow {

struct PairList {
  using V = Vec<2>;
  // Half list.
  std::vector<std::uint32_t> row;      // size n + 1
  std::vector<std::uint32_t> partner;  // size slots
  // Per slot: contact state of the current step and the spring history (double-buffered:
  // forces read spring_old and write spring_new, so no slot is read and written at once).
  std::vector<std::uint8_t> active;    // written by detect
  std::vector<std::uint8_t> sliding;   // written by forces
  std::vector<V> spring_old, spring_new;
  std::vector<double> gamma;           // normal damping coefficient of the pair (set at rebuild)
  std::vector<double> fn, ft2;         // normal force and squared tangential force of the step
  // Per slot results of the slots force mode, for the higher id's gather: the force on the
  // lower id (+0 when not touching) and the torque on the higher id (-0 when not touching), so
  // that adding -force and tau_hi of an open slot leaves a sum bit-for-bit unchanged.
  std::vector<V> force;
  std::vector<double> tau_hi;
  // Energy budget per slot (only when it is on): the dissipative part of the normal force
  // fn - kn delta, the tangential force, the normal, and the change of spring energy.
  std::vector<double> bud_dn, bud_ds;
  std::vector<V> bud_ft, bud_n;
  // Transpose of the half list: slots whose partner is this particle, ascending lower id.
  std::vector<std::uint32_t> in_row, in_slot;
  // Full adjacency (pair-twice force mode only).
  std::vector<std::uint32_t> adj_row, adj_partner, adj_slot;

  std::size_t slots() const { return partner.size(); }
  std::vector<std::uint32_t>& adj_fill_scratch() { return adj_fill_; }
  std::size_t rows() const { return row.empty() ? 0 : row.size() - 1; }

  // Sizes the per-slot arrays after row/partner were filled; the slots-mode results and the
  // energy terms only when used (memory: 10^6 grains must fit in 1 GiB).
  void size_slots(bool energy, bool slot_results);

 private:
  std::vector<std::uint32_t> adj_fill_;
};

// Copies spring_old of pairs present in both lists (rows matched by particle, partners by a
// merge of the two ascending rows); new pairs start with a zero spring.
void merge_history(const PairList& old_list, PairList& new_list, Executor& exec, std::size_t grain);

// Fills in_row / in_slot from the half list, and adj_row / adj_partner / adj_slot when full.
void build_adjacency(PairList& list, Executor& exec, std::size_t grain, bool full);

}  // namespace grainflow
