// Wall motion and wall contacts of a Simulation: the law's wall loop over the wall candidates.
#include <algorithm>
#include <cstdint>

#include "engine/core/math.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow {

// The walls at t + dt. Their velocity is taken at the time of the grains' velocity in the
// forces: t + dt for Gear (the predicted state), t + dt/2 for velocity Verlet (the forces see
// the half-step velocity). Taking it at t + dt with Verlet made the wall's relative velocity
// lag by dt/2, a spurious damping at the top of the stroke (overlap 1.77e-4 vs Gear's 1.5e-4 at
// Gamma = 0.85, issue 16).
template <int D>
void SimulationT<D>::stage_walls() {
  const double t_next = static_cast<double>(st_.step + 1) * d_.dt;
  // (shaking.wall_velocity = "end_of_step": t + dt whatever the integrator, as LAMMPS's wiggle.)
  const bool half =
      cfg_.simulation.integrator == IntegratorKind::verlet && cfg_.shaking.wall_velocity == WallVelocityTime::grains;
  const double t_velocity = half ? t_next - 0.5 * d_.dt : t_next;
  for (int w = 0; w < walls; ++w) {
    Wall<D>& wall = walls_[static_cast<std::size_t>(w)];
    wall = box_.wall(w, t_next);
    wall.velocity = box_.wall(w, t_velocity).velocity;
  }
}

template <int D>
WallForceArgs<D> SimulationT<D>::wall_force_args() {
  WallForceArgs<D> a{};
  for (int w = 0; w < walls; ++w) {
    if (!box_.enabled[static_cast<std::size_t>(w)]) continue;
    const Wall<D>& wall = walls_[static_cast<std::size_t>(w)];
    a.wall_id[a.walls] = w;
    for (int c = 0; c < D; ++c) {
      a.point[a.walls][c] = wall.point[c];
      a.normal[a.walls][c] = wall.normal[c];
      a.velocity[a.walls][c] = wall.velocity[c];
    }
    ++a.walls;
  }
  a.x = flat(p_.x);
  a.v = flat(p_.v);
  a.w = flat(p_.w);
  a.r = p_.radius.data();
  a.ids = wall_list_all_ ? nullptr : wall_list_.data();
  // (The energy budget reads every (candidate, wall) slot's terms each step: all are evaluated.)
  if (!wall_list_all_ && wall_near_.size() == wall_list_.size() && !cfg_.simulation.energy_budget)
    a.near = wall_near_.data();
  a.constants = wall_constants_.data();
  a.history = wall_history_.data();
  a.f_wall = flat(f_wall_);
  a.tau_wall = flat(tau_wall_);
  a.power = wall_power_.data();
  a.active = wall_active_.data();
  if (cfg_.simulation.energy_budget) {
    a.bud_dn = wall_bud_dn_.data();
    a.bud_ds = wall_bud_ds_.data();
    a.bud_ft = flat(wall_bud_ft_);
    a.bud_delta = wall_bud_delta_.data();
    if (!wall_bud_dr_.empty()) a.bud_dr = wall_bud_dr_.data();
    a.sliding = wall_sliding_.data();
  }
  a.dt = d_.dt;
  a.max_overlap = cfg_.simulation.max_overlap;
  a.escaped = &guard_escaped_;
  a.material = p_.material.data();
  a.materials = law_->materials();
  a.contact_force = wall_force_.empty() ? nullptr : wall_force_.data();
  return a;
}

// The wall forces of the wall candidates among grains [b, e): a range of the wall candidate list
// (ascending ids; every grain when the list is all of them). Called by the forces stage on each
// of its blocks.
template <int D>
void SimulationT<D>::wall_forces_of(const WallForceArgs<D>& a, std::size_t b, std::size_t e) {
  std::size_t kb = b, ke = e;
  if (!wall_list_all_) {  // (an empty list has a null data(): a.ids cannot tell)
    kb = static_cast<std::size_t>(std::lower_bound(wall_list_.begin(), wall_list_.end(), b) - wall_list_.begin());
    ke = static_cast<std::size_t>(std::lower_bound(wall_list_.begin() + static_cast<long>(kb), wall_list_.end(), e) -
                                  wall_list_.begin());
  }
  if (kb == ke) return;
  if (const int flags = law_->wall_forces(a, kb, ke)) guard_flag_.fetch_or(flags, std::memory_order_relaxed);
}

template <int D>
const double* SimulationT<D>::wall_history_of(std::size_t i) const {
  const std::int64_t c = wall_row_of(i);
  const std::size_t per = law_->wall_history_stride() * walls;
  return c < 0 ? wall_zeros_.data() : wall_history_.data() + per * static_cast<std::size_t>(c);
}

template <int D>
const double* SimulationT<D>::wall_force_of(std::size_t i) const {
  const std::int64_t c = wall_row_of(i);
  constexpr std::size_t per = static_cast<std::size_t>(D) * walls;
  return c < 0 || wall_force_.empty() ? wall_zeros_.data() : wall_force_.data() + per * static_cast<std::size_t>(c);
}

template <int D>
std::vector<double> SimulationT<D>::wall_history() const {
  const std::size_t per = law_->wall_history_stride() * walls;
  std::vector<double> all(per * p_.size(), 0.0);
  for (std::size_t i = 0; i < p_.size(); ++i)
    std::copy_n(wall_history_of(i), per, all.begin() + static_cast<long>(per * i));
  return all;
}

template <int D>
void SimulationT<D>::remap_wall_rows(std::vector<std::uint32_t>& next) {
  const std::size_t hs = law_->wall_history_stride(), cs = law_->wall_constant_stride();
  const std::size_t m = next.size();
  const std::vector<std::uint32_t>& old = wall_list_;
  // Each array's rows (per doubles each) in the order of next: copied from the old row of the
  // same grain, or new (fill).
  auto move_rows = [&](auto& arr, auto& scratch, std::size_t per, auto&& fill) {
    scratch.resize(per * m);
    std::size_t o = 0;
    for (std::size_t c = 0; c < m; ++c) {
      const std::uint32_t i = next[c];
      while (o < old.size() && old[o] < i) ++o;
      auto* to = scratch.data() + per * c;
      if (o < old.size() && old[o] == i)
        std::copy_n(arr.data() + per * o, per, to);
      else
        fill(to, i);
    }
    arr.swap(scratch);
  };
  auto zeros = [](std::size_t per) { return [per](double* to, std::uint32_t) { std::fill_n(to, per, 0.0); }; };
  move_rows(wall_history_, wall_scratch_, hs * walls, zeros(hs * walls));
  move_rows(wall_constants_, wall_scratch_, cs * walls, [&](double* to, std::uint32_t i) {
    for (int w = 0; w < walls; ++w)
      law_->pair_constants(w, p_.material[i], p_.mass[i], p_.radius[i], to + cs * static_cast<std::size_t>(w));
  });
  move_rows(wall_force_, wall_scratch_, static_cast<std::size_t>(D) * walls,
            zeros(static_cast<std::size_t>(D) * walls));
  if (cfg_.simulation.energy_budget) {
    for (auto* a : {&wall_bud_dn_, &wall_bud_ds_, &wall_bud_delta_}) move_rows(*a, wall_scratch_, walls, zeros(walls));
    if (law_->wall_rolls()) move_rows(wall_bud_dr_, wall_scratch_, walls, zeros(walls));
    move_rows(wall_bud_ft_, wall_scratch_v_, walls, [&](V* to, std::uint32_t) { std::fill_n(to, walls, V::Zero()); });
  }
  for (std::uint32_t i : old) wall_row_[i] = -1;
  for (std::size_t c = 0; c < m; ++c) wall_row_[next[c]] = static_cast<std::int32_t>(c);
  wall_list_.swap(next);
  wall_near_.clear();  // (update_wall_list builds it for its own lists)
}

template <int D>
void SimulationT<D>::set_wall_state(const std::vector<double>& history, const std::vector<double>* forces) {
  const std::size_t n = p_.size();
  const std::size_t per = law_->wall_history_stride() * walls;
  constexpr std::size_t fper = static_cast<std::size_t>(D) * walls;
  auto row_set = [&](std::size_t i) {
    return wall_active_[i] != 0 || (history.size() == per * n && !all_plus_zero(history.data() + per * i, per));
  };
  if (!wall_list_all_) {
    // The grains with a spring or a contact, until update_wall_list builds the list (it keeps
    // them: a grain touching a wall stays a candidate).
    std::vector<std::uint32_t> none;
    remap_wall_rows(none);
    wall_list_next_.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (row_set(i)) wall_list_next_.push_back(static_cast<std::uint32_t>(i));
    remap_wall_rows(wall_list_next_);
    wall_list_stale_ = true;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t c = wall_row_of(i);
    if (c < 0) continue;
    const auto cu = static_cast<std::size_t>(c);
    if (history.size() == per * n)
      std::copy_n(history.begin() + static_cast<long>(per * i), per,
                  wall_history_.begin() + static_cast<long>(per * cu));
    if (forces && forces->size() == fper * n && !wall_force_.empty())
      std::copy_n(forces->begin() + static_cast<long>(fper * i), fper,
                  wall_force_.begin() + static_cast<long>(fper * cu));
  }
}

#define GRAINFLOW_INSTANTIATE(D)                                                                   \
  template void SimulationT<D>::stage_walls();                                                     \
  template WallForceArgs<D> SimulationT<D>::wall_force_args();                                     \
  template void SimulationT<D>::wall_forces_of(const WallForceArgs<D>&, std::size_t, std::size_t); \
  template const double* SimulationT<D>::wall_history_of(std::size_t) const;                       \
  template const double* SimulationT<D>::wall_force_of(std::size_t) const;                         \
  template std::vector<double> SimulationT<D>::wall_history() const;                               \
  template void SimulationT<D>::remap_wall_rows(std::vector<std::uint32_t>&);                      \
  template void SimulationT<D>::set_wall_state(const std::vector<double>&, const std::vector<double>*);
GRAINFLOW_INSTANTIATE(2)
GRAINFLOW_INSTANTIATE(3)
#undef GRAINFLOW_INSTANTIATE

}  // namespace grainflow
