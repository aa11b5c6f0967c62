// Neighbour management of a Simulation: candidate rebuilds with the history merge, the law's
// pair constants, the drift-relative rebuild check, the wall candidate list, and detect.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "engine/sim/simulation.hpp"

namespace grainflow {

// Wall candidates are the grains within this many skins of a wall at the list's build (see
// update_wall_list); the list is rebuilt when a wall moved half a skin relative to the drift.
inline constexpr double wall_list_margin_skins = 1.5;

// A list whose partners and springs take at least this many bytes is compacted at a rebuild
// (compact_history: memory); a smaller one stays whole in the spare list, whose capacity the
// next rebuild reuses (the compaction's two passes cost 6 % of the shaken sample's serial run,
// which rebuilds every ~6 steps; 10^6 spheres in 3D hold 230 MB of them).
inline constexpr std::size_t compact_springs_above = std::size_t{32} << 20;

template <int D>
void SimulationT<D>::rebuild(double skin) {
  auto& next = *next_;
  // A large list being replaced keeps only its loaded springs (the merge's input) while the new
  // one is built.
  const bool compact =
      list_->slots() * (sizeof(std::uint32_t) + sizeof(double) * list_->history_stride) >= compact_springs_above;
  if (compact) compact_history(*list_, *springs_, *exec_, grain_);
  const PairListT<D>& merge_from = compact ? *springs_ : *list_;
  if (grid_)
    grid_->build_pairs(p_, skin, cfg_.neighbours.insertion, *exec_, grain_, next);
  else
    build_all_pairs(p_, skin, *exec_, grain_, next);
  next.take_step_buffers(*list_);  // (memory: one set of step buffers, not two)
  next.size_slots(cfg_.simulation.energy_budget, keeps_slot_forces(), gathers(), keeps_contact_forces());
  // The merge's blocks also set the law's pair constants and the reference positions of their
  // rows: one loop instead of three (a 2-thread loop's fork and join took ~2 us here, against a
  // 2-thread rebuild of the shaken sample of ~150 us).
  const ContactModel<D>& law = *law_;
  const auto rows_too = [&](std::size_t b, std::size_t e) {
    law.pair_constants_rows(next.row.data(), next.partner.data(), p_.mass.data(), p_.radius.data(), p_.material.data(),
                            b, e, next.constants.data());
    if (skin > 0)
      std::copy(p_.x.begin() + static_cast<long>(b), p_.x.begin() + static_cast<long>(e),
                x_ref_.begin() + static_cast<long>(b));
  };
  const Executor::Body also(rows_too);
  merge_history(merge_from, next, *exec_, grain_, &also);
  build_adjacency(next, *exec_, grain_, cfg_.parallel.force_mode == ForceMode::pair_twice, !direct_sums());
  std::swap(list_, next_);
  build_tiles();
  if (skin > 0) {
    st_.steps_since_rebuild = 0;
    ++st_.rebuilds;
  }
  wall_list_stale_ = true;
}

// The tiles of a step with direct sums on several threads (see tile_forces): one per thread,
// cut where the rows' candidates plus rows (a row's own work) reach each thread's share; then
// each tile's crossings (candidates whose partner lies in a later tile) in row and slot order,
// counted and listed by the tiles in parallel, and the same crossings by higher id (`into`).
// None of this changes a sum's order, so the bits are the single block's whatever the cut.
template <int D>
void SimulationT<D>::build_tiles() {
  Tiles& tl = tiles_;
  // One tile per thread, but no tile smaller than the executor's grain: a bed the executor would
  // run as one block (n <= grain) stays one tile, as before the tiles (100 grains at 2 threads:
  // 3.5 times slower with two tiles, their fork, join and waits in a 4.5 us step).
  const std::size_t n = p_.size();
  const std::size_t tiles =
      direct_sums() ? std::clamp<std::size_t>(n / std::max<std::size_t>(grain_, 1), 1, exec_->threads()) : 1;
  if (tiles <= 1 || n == 0) {
    tl.row.clear();
    return;
  }
  const std::uint32_t* row = list_->row.data();
  const std::uint32_t* partner = list_->partner.data();
  // A row's weight is its candidates + 1; each tile of the last cut has a measured time per unit
  // of weight (uniform for the first cut, or when a tile has no measured step). The predicted
  // time of rows [0, i) is then a monotone function, and the new cut puts each boundary where
  // it reaches t / tiles of the whole (binary search).
  auto weight_below = [&](std::size_t i) { return static_cast<double>(std::uint64_t{row[i]} + i); };
  bool measured = tl.row.size() == tiles + 1 && tl.best.size() == tiles && tl.step.size() == tiles;
  for (std::size_t t = 0; measured && t < tiles; ++t) {
    tl.best[t] = std::min(tl.best[t], tl.step[t]);  // (the last step before this build)
    measured = tl.best[t] > 0 && tl.best[t] < std::numeric_limits<double>::infinity();
  }
  std::vector<double>& rate = tl.weight;  // (the old tiles' weights become their rates)
  std::vector<std::uint32_t>& old = tl.old_row;
  if (measured) {
    old = tl.row;
    for (std::size_t t = 0; t < tiles; ++t) rate[t] = tl.best[t] / std::max(rate[t], 1.0);
  }
  auto predicted = [&](std::size_t i) {
    if (!measured) return weight_below(i);
    double s = 0;
    for (std::size_t t = 0; t < tiles; ++t) {
      const std::size_t b = std::min<std::size_t>(old[t], n), e = std::min<std::size_t>(old[t + 1], n);
      const std::size_t c = std::clamp(i, b, std::max(b, e));
      s += rate[t] * (weight_below(c) - weight_below(b));
    }
    return s;
  };
  tl.row.resize(tiles + 1);
  tl.cross.assign(tiles + 1, 0);
  tl.in.resize(tiles + 1);
  const double total = predicted(n);
  tl.row[0] = 0;
  for (std::size_t t = 1; t < tiles; ++t) {
    const double target = total * static_cast<double>(t) / static_cast<double>(tiles);
    std::size_t lo = tl.row[t - 1], hi = n;
    while (lo < hi) {
      const std::size_t mid = (lo + hi) / 2;
      if (predicted(mid) < target)
        lo = mid + 1;
      else
        hi = mid;
    }
    tl.row[t] = static_cast<std::uint32_t>(lo);
  }
  tl.row[tiles] = static_cast<std::uint32_t>(n);
  tl.weight.resize(tiles);
  for (std::size_t t = 0; t < tiles; ++t) tl.weight[t] = weight_below(tl.row[t + 1]) - weight_below(tl.row[t]);
  // (+inf: the first step of the cut folds nothing into best; see tile_forces)
  tl.step.assign(tiles, std::numeric_limits<double>::infinity());
  tl.best.assign(tiles, std::numeric_limits<double>::infinity());
  // A tile's rows are one range of slots: counted without a branch, then listed with one rarely
  // taken branch per slot (the row found by walking on from the last one).
  auto scan = [&](bool fill) {
    exec_->for_blocks(tiles, 1, site_tiles, [&](std::size_t b, std::size_t e) {
      for (std::size_t t = b; t < e; ++t) {
        const std::uint32_t end = tl.row[t + 1], k0 = row[tl.row[t]], k1 = row[end];
        if (!fill) {
          std::uint32_t c = 0;
          for (std::uint32_t k = k0; k < k1; ++k) c += partner[k] >= end;
          tl.cross[t + 1] = c;
          continue;
        }
        std::uint32_t c = tl.cross[t], i = tl.row[t];
        for (std::uint32_t k = k0; k < k1; ++k) {
          if (partner[k] < end) [[likely]]
            continue;
          while (row[i + 1] <= k) ++i;
          tl.slot[c] = k;
          tl.from_row[c] = i;
          tl.into[c] = std::uint64_t{partner[k]} << 32 | c;
          ++c;
        }
      }
    });
  };
  scan(false);
  for (std::size_t t = 0; t < tiles; ++t) tl.cross[t + 1] += tl.cross[t];
  const std::size_t crossings = tl.cross[tiles];
  if (crossings > std::numeric_limits<std::uint32_t>::max())
    throw std::length_error("grainflow: more than 2^32 tile crossings");
  tl.slot.resize(crossings);
  tl.from_row.resize(crossings);
  tl.into.resize(crossings);
  scan(true);
  std::sort(tl.into.begin(), tl.into.end());
  for (std::size_t t = 0; t <= tiles; ++t)
    tl.in[t] = static_cast<std::uint32_t>(
        std::lower_bound(tl.into.begin(), tl.into.end(), std::uint64_t{tl.row[t]} << 32) - tl.into.begin());
  constexpr std::size_t R = static_cast<std::size_t>(rot_dofs<D>);
  tl.f.resize(D * crossings);
  tl.tlo.resize(R * crossings);
  tl.thi.resize(R * crossings);
  // Parts of at least 16 crossings (a claim costs a cache line's trip), about 8 per tile.
  tl.part = std::max<std::size_t>(16, crossings / (8 * tiles));
  const std::size_t parts = (crossings + tl.part - 1) / tl.part;
  if (parts > tl.states) {  // (zeros: free in every epoch)
    tl.states = std::max(parts, 2 * tl.states);
    tl.state = std::make_unique<std::atomic<std::uint64_t>[]>(tl.states);
  }
}

template <int D>
void SimulationT<D>::domain_start() {
  exec_->execute([&] {
    hooks_->redistribute(*this);
    rebuild(d_.skin);
  });
  initial_contacts();
}

template <int D>
void SimulationT<D>::replace_particles(Particles<D>& p, std::vector<double>& wall_history,
                                       std::vector<std::uint8_t>& wall_active, PairListT<D>& old_list) {
  const std::size_t n = p.size();
  std::swap(p_, p);
  if (cfg_.simulation.integrator == IntegratorKind::verlet) p_.drop_gear_derivatives();
  wall_active_.swap(wall_active);
  // The wall rows of the new grains: none yet, then those of set_wall_state.
  if (wall_list_all_) {
    const std::size_t wall_hs = law_->wall_history_stride(), wall_cs = law_->wall_constant_stride();
    wall_constants_.assign(wall_cs * walls * n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      for (int w = 0; w < walls; ++w)
        law_->pair_constants(w, p_.material[i], p_.mass[i], p_.radius[i],
                             wall_constants_.data() + wall_cs * (walls * i + static_cast<std::size_t>(w)));
    wall_history_.assign(wall_hs * walls * n, 0.0);
    wall_force_.assign(static_cast<std::size_t>(D) * walls * n, 0.0);
  } else {
    wall_list_.clear();
    wall_history_.clear();
    wall_constants_.clear();
    wall_force_.clear();
    for (auto* a : {&wall_bud_dn_, &wall_bud_ds_, &wall_bud_delta_, &wall_bud_dr_}) a->clear();
    wall_bud_ft_.clear();
    wall_row_.assign(n, -1);
  }
  set_wall_state(wall_history);
  x_ref_ = p_.x;
  f_wall_.assign(n, V::Zero());
  tau_wall_.assign(n, SpinTraits<D>::zero());
  wall_power_.assign(n, 0.0);
  budget_partial_.assign(5 * ((n + budget_chunk - 1) / budget_chunk), 0);
  intruder_ = -1;
  for (std::size_t i = 0; i < n && intruder_ < 0; ++i)
    if (p_.type[i] == ParticleType::intruder) intruder_ = static_cast<std::int32_t>(i);
  old_list.history_stride = list_->history_stride;
  old_list.constant_stride = list_->constant_stride;
  old_list.rolling_budget = list_->rolling_budget;
  old_list.double_buffered = list_->double_buffered;
  std::swap(*list_, old_list);
  if (list_->double_buffered) list_->history_new.resize(list_->history_old.size());
  if (grid_) grid_->classify(p_);
  wall_list_stale_ = true;
}

template <int D>
void SimulationT<D>::set_pair_constants(PairListT<D>& l) {
  const ContactModel<D>& law = *law_;
  exec_->for_blocks(p_.size(), grain_, site_merge, [&](std::size_t b, std::size_t e) {
    law.pair_constants_rows(l.row.data(), l.partner.data(), p_.mass.data(), p_.radius.data(), p_.material.data(), b, e,
                            l.constants.data());
  });
}

template <int D>
void SimulationT<D>::stage_neighbours() {
  if (cfg_.simulation.detector == DetectorKind::all_pairs || (p_.size() == 0 && !hooks_)) return;
  // The candidate list stays valid while no pair has approached by a skin: with a common
  // vector c and every grain within R of it, |dx_i - dx_j| <= 2R. c = 0 is the classic check
  // (R = the largest displacement); the default also tries c at the centre of the
  // displacements' bounding box and keeps the smaller R, so a bed that moves with its shaken
  // box, or flies as a whole, does not rebuild for that motion alone. Either choice gives the
  // same contacts and bit-identical results (only when the list is rebuilt changes; open
  // candidates add nothing).
  double box[displacement_box_size<D>];
  bool bad = false;
  for (std::size_t c = 0; c < displacement_box_size<D>; ++c) box[c] = -std::numeric_limits<double>::infinity();
  for (const DisplacementBox& t : disp_box_) {
    for (std::size_t c = 0; c < displacement_box_size<D>; ++c) box[c] = std::max(box[c], t.v[c].load());
    bad |= t.bad.load();
  }
  // A domain of a decomposed run: the ghosts' state from their owners, and the box of every
  // domain's owned grains (its own box counts the ghosts' local predictions, which are wrong).
  if (hooks_) hooks_->exchange(*this, box, bad);
  double lo[D], hi[D];
  for (int c = 0; c < D; ++c) {
    lo[c] = -box[2 * c];
    hi[c] = box[2 * c + 1];
  }
  // R about c = 0 is the largest displacement itself; the smaller of the two R wins.
  double reach = std::sqrt(box[2 * D]);
  drift_ = V::Zero();
  double reach_drift;
  if constexpr (D == 2) {
    reach_drift = 0.5 * std::hypot(hi[0] - lo[0], hi[1] - lo[1]);
  } else {
    reach_drift = 0.5 * std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  }
  if (cfg_.neighbours.drift && reach_drift < reach) {
    for (int c = 0; c < D; ++c) drift_[c] = 0.5 * (lo[c] + hi[c]);
    reach = reach_drift;
  }
  const long every = cfg_.neighbours.rebuild_every;
  if (bad || !(2.0 * reach < d_.skin) || (every > 0 && st_.steps_since_rebuild >= every)) {
    if (hooks_) hooks_->redistribute(*this);
    rebuild(d_.skin);
    drift_ = V::Zero();
  }
  update_wall_list();
}

// Grains that may touch a wall. Between neighbour rebuilds every grain's displacement from
// x_ref stays within skin/2 of the common drift c (stage_neighbours), so relative to c a grain
// moves less than one skin between two builds of this list; the list is also rebuilt when a
// wall has moved skin/2 along its normal relative to c (shaking, or the bed flying). A grain's
// gap to a wall therefore shrinks by less than 1.5 skin between builds, and one whose gap to
// every wall was >= 1.5 skin at the build cannot touch one before the next; grains touching a
// wall at the previous step always stay in (so their springs are released by the wall
// kernel). Non-candidates keep zero springs and zero wall forces: results do not depend on when
// the list was built. Serial: O(N) at builds only (a parallel test of the grains took the same
// time at 2 threads on the shaken sample, and twice the CPU: perf).
template <int D>
void SimulationT<D>::update_wall_list() {
  if (wall_list_all_) return;
  const double t_next = static_cast<double>(st_.step + 1) * d_.dt;
  std::array<Wall<D>, walls> wl{};
  std::array<double, walls> off{};
  bool need = wall_list_stale_;
  for (int w = 0; w < walls; ++w) {
    const auto wu = static_cast<std::size_t>(w);
    if (!box_.enabled[wu]) continue;
    wl[wu] = box_.wall(w, t_next);
    off[wu] = wl[wu].point.dot(wl[wu].normal);
    const double rel = (off[wu] - wall_ref_offset_[wu]) - (drift_ - wall_ref_drift_).dot(wl[wu].normal);
    need |= !(std::abs(rel) < 0.5 * d_.skin);
  }
  if (!need) return;
  const double margin = wall_list_margin_skins * d_.skin;
  std::vector<std::uint32_t>& next = wall_list_next_;
  std::vector<std::uint8_t>& near = wall_near_next_;  // each candidate's walls (WallForceArgs::near)
  next.clear();
  near.clear();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    // The walls it touched at its last evaluation, and those within the margin (the argument
    // above holds wall by wall).
    unsigned bits = wall_active_[i];
    for (int w = 0; w < walls; ++w) {
      const auto wu = static_cast<std::size_t>(w);
      if (box_.enabled[wu] && !((p_.x[i] - wl[wu].point).dot(wl[wu].normal) - p_.radius[i] >= margin)) bits |= 1u << w;
    }
    if (bits == 0) continue;
    next.push_back(static_cast<std::uint32_t>(i));
    near.push_back(static_cast<std::uint8_t>(bits));
  }
  // A grain that leaves had its springs released at its last evaluation (and booked): its rows
  // go, and it books nothing from now on.
  remap_wall_rows(next);
  wall_near_.swap(near);
  // ... and any wall whose spring is loaded (a restored one).
  const std::size_t hs = law_->wall_history_stride();
  for (std::size_t c = 0; c < wall_list_.size(); ++c)
    for (int w = 0; w < walls; ++w) {
      const double* h = wall_history_.data() + hs * (walls * c + static_cast<std::size_t>(w));
      if (std::any_of(h, h + hs, [](double v) { return v != 0.0; }))
        wall_near_[c] |= static_cast<std::uint8_t>(1u << w);
    }
  wall_ref_offset_ = off;
  wall_ref_drift_ = drift_;
  wall_list_stale_ = false;
}

// The contacts of the start state, for the observables of step 0 (trace row 0, frame 0): the
// touching candidate pairs and the grains touching a wall. The step recomputes both before it
// uses them (a wall contact only adds its grain to the wall candidates, whose results do not
// depend on the list), so no result changes.
template <int D>
void SimulationT<D>::initial_contacts() {
  auto& l = *list_;
  if (l.active.size() == l.slots())
    for (std::size_t i = 0; i < p_.size(); ++i)
      for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
        const std::uint32_t j = l.partner[k];
        l.active[k] = std::sqrt((p_.x[i] - p_.x[j]).squaredNorm()) < p_.radius[i] + p_.radius[j];
      }
  for (std::size_t i = 0; i < p_.size(); ++i) {
    std::uint8_t bits = 0;
    for (int w = 0; w < walls; ++w) {
      const auto wu = static_cast<std::size_t>(w);
      if (box_.enabled[wu] && p_.radius[i] - (p_.x[i] - walls_[wu].point).dot(walls_[wu].normal) > 0.0)
        bits |= static_cast<std::uint8_t>(1u << w);
    }
    wall_active_[i] = bits;
  }
}

template <int D>
void SimulationT<D>::stage_detect() {
  // The simplest search: all pairs, every step, no skin; history merged like any rebuild.
  if (cfg_.simulation.detector == DetectorKind::all_pairs) rebuild(0.0);
  // In the slots force mode the contact test is fused into the force loop (one pass over the
  // candidates instead of two); the paper's pair-twice mode keeps it here.
  if (cfg_.parallel.force_mode == ForceMode::slots) return;
  auto& l = *list_;
  const double max_overlap = cfg_.simulation.max_overlap;
  exec_->for_blocks(p_.size(), grain_, site_detect, [&](std::size_t b, std::size_t e) {
    bool bad = false;
    for (std::size_t i = b; i < e; ++i)
      for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
        const std::uint32_t j = l.partner[k];
        const double dist = std::sqrt((p_.x[i] - p_.x[j]).squaredNorm());
        const double reach = p_.radius[i] + p_.radius[j];
        l.active[k] = dist < reach;
        bad |= reach - dist > max_overlap * std::min(p_.radius[i], p_.radius[j]);
      }
    if (bad) guard_flag_.fetch_or(guard_overlap, std::memory_order_relaxed);
  });
}

// Member instantiations (the class itself is instantiated in simulation.cpp).
#define GRAINFLOW_INSTANTIATE(D)                                                                                   \
  template void SimulationT<D>::rebuild(double);                                                                   \
  template void SimulationT<D>::set_pair_constants(PairListT<D>&);                                                 \
  template void SimulationT<D>::stage_neighbours();                                                                \
  template void SimulationT<D>::domain_start();                                                                    \
  template void SimulationT<D>::replace_particles(Particles<D>&, std::vector<double>&, std::vector<std::uint8_t>&, \
                                                  PairListT<D>&);                                                  \
  template void SimulationT<D>::update_wall_list();                                                                \
  template void SimulationT<D>::stage_detect();                                                                    \
  template void SimulationT<D>::initial_contacts();
GRAINFLOW_INSTANTIATE(2)
GRAINFLOW_INSTANTIATE(3)
#undef GRAINFLOW_INSTANTIATE

}  // namespace grainflow
