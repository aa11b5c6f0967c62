// Wall motion and wall contacts of a Simulation: the law's wall loop over the wall candidates.
#include <algorithm>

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
  const double t_velocity = cfg_.simulation.integrator == IntegratorKind::verlet ? t_next - 0.5 * d_.dt : t_next;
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
  if (a.ids) {
    kb = static_cast<std::size_t>(std::lower_bound(wall_list_.begin(), wall_list_.end(), b) - wall_list_.begin());
    ke = static_cast<std::size_t>(std::lower_bound(wall_list_.begin() + static_cast<long>(kb), wall_list_.end(), e) -
                                  wall_list_.begin());
  }
  if (kb == ke) return;
  if (const int flags = law_->wall_forces(a, kb, ke)) guard_flag_.fetch_or(flags, std::memory_order_relaxed);
}

#define GRAINFLOW_INSTANTIATE(D)                               \
  template void SimulationT<D>::stage_walls();                 \
  template WallForceArgs<D> SimulationT<D>::wall_force_args(); \
  template void SimulationT<D>::wall_forces_of(const WallForceArgs<D>&, std::size_t, std::size_t);
GRAINFLOW_INSTANTIATE(2)
GRAINFLOW_INSTANTIATE(3)
#undef GRAINFLOW_INSTANTIATE

}  // namespace grainflow
