// The observers of a Simulation: observables (energies asked of the law), the energy budget,
// the convection field, the state hash, the contact count and the run-time guards. None of
// them changes the state.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <sstream>

#include "engine/core/hash.hpp"
#include "engine/core/math.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow {

// The energy budget, consistent with velocity Verlet: a force F of step n+1 changes the kinetic
// energy over its two half kicks by exactly F . v_{n+1} dt, with v_{n+1} the corrected velocity.
// So each contact's dissipation is the work of its force on the relative motion at v_{n+1} minus
// the change of its stored elastic energy:
//   normal:     (fn - fn_elastic(delta)) (-v_rel . n) dt                  (damping and the clamp)
//   tangential: -ft . v_rel dt - (E_t(s_{n+1}) - E_t(s_n))   (sliding when capped, else
//               tangential; includes the spring lost to re-projection and to opening contacts)
// with fn_elastic and E_t the law's (for the linear law k_n delta and k_t |s|^2 / 2), and the
// wall work is F_wall . v_wall(t_{n+1}) dt. Serial, fixed order: reproducible. For Gear it is
// exact only to the order of the scheme. (Found and derived by the Brazil-nut study: the first
// version counted power at the predicted velocity and missed wall contacts.)
namespace {

// v_rel without its normal part removed: dv + the rotation term, as the law forms it.
template <int D>
inline void budget_rel_velocity(const double* n, const double* dv, const double* spin, double* out) {
  if constexpr (D == 2) {
    out[0] = dv[0] + spin[0] * n[1];
    out[1] = dv[1] - spin[0] * n[0];
  } else {
    out[0] = dv[0] - (spin[1] * n[2] - spin[2] * n[1]);
    out[1] = dv[1] - (spin[2] * n[0] - spin[0] * n[2]);
    out[2] = dv[2] - (spin[0] * n[1] - spin[1] * n[0]);
  }
}

template <int D>
inline double budget_dot(const double* a, const double* b) {
  double s = a[0] * b[0];
  for (int c = 1; c < D; ++c) s += a[c] * b[c];
  return s;
}

// The pair terms of grain i's slots [k0, k1), added to sums in slot order. A function of its
// own with restrict pointers: as a lambda over captured references, the select of the sliding
// or tangential sum by reference kept every sum in memory and reloaded every pointer per slot
// (the pass cost half of the force kernel's time). Same operations, same order, same bits.
template <int D>
inline void budget_row(std::size_t i, std::uint32_t k0, std::uint32_t k1, const std::uint32_t* __restrict partner,
                       const std::uint8_t* __restrict active, const std::uint8_t* __restrict sliding,
                       const double* __restrict bn, const double* __restrict bft, const double* __restrict bdn,
                       const double* __restrict bds, const double* __restrict bdl, const double* __restrict bdr,
                       const double* __restrict v, const double* __restrict w, const double* __restrict r, double dt,
                       double* __restrict sums) {
  constexpr int RD = rot_dofs<D>;
  double cn = sums[0], ct = sums[1], cs = sums[2], cr = sums[3];
  for (std::uint32_t k = k0; k < k1; ++k) {
    // An open slot's terms are exact zeros but for the spring energy it released (bud_dn =
    // bud_ft = 0 there): its power terms add +-0, which leaves the sums' bits alone (they start
    // at +0 and never become -0), so they are skipped.
    if (!active[k]) {
      ct += -bds[k];
      if (bdr) cr += bdr[k];
      continue;
    }
    const std::uint32_t j = partner[k];
    const double* n = bn + D * k;
    double spin[RD], dv[D], vr[D];
    // The lever arms of the law's contact point (kernels_impl.hpp): r - delta/2.
    const double ai = r[i] - 0.5 * bdl[k], aj = r[j] - 0.5 * bdl[k];
    for (int c = 0; c < RD; ++c) spin[c] = w[RD * i + c] * ai + w[RD * j + c] * aj;
    for (int c = 0; c < D; ++c) dv[c] = v[D * i + c] - v[D * j + c];
    budget_rel_velocity<D>(n, dv, spin, vr);
    cn += bdn[k] * (-budget_dot<D>(vr, n)) * dt;
    const double t = -budget_dot<D>(bft + D * k, vr) * dt - bds[k];
    if (sliding[k])
      cs += t;
    else
      ct += t;
    if (bdr) cr += bdr[k];
  }
  sums[0] = cn;
  sums[1] = ct;
  sums[2] = cs;
  sums[3] = cr;
}

}  // namespace

template <int D>
void SimulationT<D>::accumulate_budget() {
  constexpr int RD = rot_dofs<D>;
  const double dt = d_.dt;
  const auto& l = *list_;
  const std::uint32_t* __restrict row = l.row.data();
  const std::uint32_t* __restrict partner = l.partner.data();
  const std::uint8_t* __restrict active = l.active.data();
  const std::uint8_t* __restrict sliding = l.sliding.data();
  const double* __restrict bn = flat(l.bud_n);
  const double* __restrict bft = flat(l.bud_ft);
  const double* __restrict bdn = l.bud_dn.data();
  const double* __restrict bds = l.bud_ds.data();
  const double* __restrict bdl = l.bud_delta.data();
  // After a fused step the corrector's pass kept the corrected velocities before predicting on.
  const double* __restrict v = ahead_ ? flat(v_seen_) : flat(p_.v);
  const double* __restrict w = ahead_ ? flat(w_seen_) : flat(p_.w);
  const double* __restrict r = p_.radius.data();
  double pn = 0, pt = 0, es = 0, pw = 0, er = 0;
  const double* __restrict bdr = l.rolling_budget ? l.bud_dr.data() : nullptr;
  // The pair terms in parallel, over fixed chunks of budget_chunk particles whose sums are
  // added in chunk order: the same bits on every backend and thread count. (A serial loop
  // here was a fifth of the shaken sample's instructions, and all of it on one thread.)
  const std::size_t np = p_.size();
  const std::size_t chunks = (np + budget_chunk - 1) / budget_chunk;
  double* __restrict partial = budget_partial_.data();
  exec_->execute([&] {
    exec_->for_blocks(chunks, 1, site_reduce, [&](std::size_t cb, std::size_t ce) {
      for (std::size_t ch = cb; ch < ce; ++ch) {
        double sums[4] = {0, 0, 0, 0};  // normal, tangential, sliding, rolling
        const std::size_t i1 = std::min(np, (ch + 1) * budget_chunk);
        for (std::size_t i = ch * budget_chunk; i < i1; ++i)
          budget_row<D>(i, row[i], row[i + 1], partner, active, sliding, bn, bft, bdn, bds, bdl, bdr, v, w, r, dt,
                        sums);
        for (int q = 0; q < 4; ++q) partial[4 * ch + q] = sums[q];
      }
    });
  });
  for (std::size_t ch = 0; ch < chunks; ++ch) {
    pn += partial[4 * ch];
    pt += partial[4 * ch + 1];
    es += partial[4 * ch + 2];
    er += partial[4 * ch + 3];
  }
  // Wall terms: only candidates can have any (the others' terms are zero, update_wall_list).
  const std::size_t count = wall_list_all_ ? p_.size() : wall_list_.size();
  for (std::size_t c = 0; c < count; ++c) {
    const std::size_t i = wall_list_all_ ? c : wall_list_[c];
    pw += wall_power_[i] * dt;
    for (int wi = 0; wi < walls; ++wi) {
      if (!box_.enabled[static_cast<std::size_t>(wi)]) continue;
      const std::size_t a = walls * i + static_cast<std::size_t>(wi);
      const Wall<D>& wall = walls_[static_cast<std::size_t>(wi)];
      double n[D], dv[D], spin[RD], vr[D], ft[D];
      for (int k = 0; k < D; ++k) {
        n[k] = wall.normal[k];
        dv[k] = v[D * i + k] - wall.velocity[k];
        ft[k] = wall_bud_ft_[a][k];
      }
      const double arm = r[i] - wall_bud_delta_[a];  // centre to the contact point on the wall
      for (int k = 0; k < RD; ++k) spin[k] = w[RD * i + k] * arm;
      budget_rel_velocity<D>(n, dv, spin, vr);
      pn += wall_bud_dn_[a] * (-budget_dot<D>(vr, n)) * dt;
      const double t = -budget_dot<D>(ft, vr) * dt - wall_bud_ds_[a];
      ((wall_sliding_[i] >> wi & 1) ? es : pt) += t;
      if (!wall_bud_dr_.empty()) er += wall_bud_dr_[a];
    }
  }
  st_.energy.normal_damping += pn;
  st_.energy.tangential_damping += pt;
  st_.energy.sliding += es;
  st_.energy.rolling += er;
  st_.energy.wall_work += pw;
}

template <int D>
std::string SimulationT<D>::check_guards() {
  const int flags = guard_flag_.load();
  if (!flags) return {};
  std::ostringstream os;
  os << "step " << st_.step << ": ";
  const std::size_t n = p_.size();
  auto finite = [](const auto& a) {
    if constexpr (std::is_same_v<std::decay_t<decltype(a)>, double>)
      return std::isfinite(a);
    else
      return a.allFinite();
  };
  auto at = [&](std::size_t i) {
    std::ostringstream p;
    p << "(" << p_.x[i][0];
    for (int c = 1; c < D; ++c) p << ", " << p_.x[i][c];
    p << ")";
    return p.str();
  };
  if (flags & guard_nan) {
    for (std::size_t i = 0; i < n; ++i)
      if (!(p_.x[i].allFinite() && p_.v[i].allFinite() && finite(p_.w[i]))) {
        os << "particle " << i << " has a non-finite state (likely cause: time step too large for k_n)";
        return os.str();
      }
  }
  if (flags & guard_escape) {
    // The particle the wall kernel flagged at its predicted position (the corrector may have
    // moved it back since).
    const std::uint64_t e = std::atomic_ref<std::uint64_t>(guard_escaped_).load();
    if (e != ~std::uint64_t{0}) {
      const std::size_t i = static_cast<std::size_t>(e >> 8);
      os << "particle " << i << " escaped the box through wall " << (e & 0xff) << " at " << at(i)
         << " (likely cause: time step too large or walls too soft)";
      return os.str();
    }
    for (std::size_t i = 0; i < n; ++i)
      for (int w = 0; w < walls; ++w)
        if (box_.enabled[static_cast<std::size_t>(w)] &&
            (p_.x[i] - walls_[static_cast<std::size_t>(w)].point).dot(walls_[static_cast<std::size_t>(w)].normal) < 0) {
          os << "particle " << i << " escaped the box through wall " << w << " at " << at(i)
             << " (likely cause: time step too large or walls too soft)";
          return os.str();
        }
  }
  os << "an overlap exceeds simulation.max_overlap = " << cfg_.simulation.max_overlap
     << " of a radius (likely cause: time step too large or k_n too small)";
  const auto& l = *list_;
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      const std::uint32_t j = l.partner[k];
      const double ov = p_.radius[i] + p_.radius[j] - std::sqrt((p_.x[i] - p_.x[j]).squaredNorm());
      if (ov > cfg_.simulation.max_overlap * std::min(p_.radius[i], p_.radius[j])) {
        os << ": particles " << i << " and " << j << " overlap by " << ov;
        return os.str();
      }
    }
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < walls; ++w) {
      if (!box_.enabled[static_cast<std::size_t>(w)]) continue;
      const auto& wall = walls_[static_cast<std::size_t>(w)];
      const double ov = p_.radius[i] - (p_.x[i] - wall.point).dot(wall.normal);
      if (ov > cfg_.simulation.max_overlap * p_.radius[i]) {
        os << ": particle " << i << " overlaps wall " << w << " by " << ov;
        return os.str();
      }
    }
  return os.str();
}

template <int D>
std::size_t SimulationT<D>::count_contacts() const {
  std::size_t c = 0;
  for (std::size_t k = 0; k < list_->slots(); ++k) c += list_->active[k];
  return c;
}

template <int D>
Observables SimulationT<D>::observe() const {
  require_current("the trace (observe)");
  Observables o;
  o.step = st_.step;
  o.time = st_.time;
  V g;
  for (int c = 0; c < D; ++c) g[c] = cfg_.gravity[static_cast<std::size_t>(c)];
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    double rot;
    if constexpr (D == 2)
      rot = 0.5 * p_.inertia[i] * p_.w[i] * p_.w[i];
    else
      rot = 0.5 * p_.inertia[i] * p_.w[i].squaredNorm();
    o.kinetic += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() + rot;
    o.potential -= p_.mass[i] * g.dot(p_.x[i]);
  }
  const auto& l = *list_;
  const ContactModel<D>& law = *law_;
  constexpr int pair = ContactModel<D>::grain_pair;
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      if (!l.active[k]) continue;
      ++o.contacts;
      const std::uint32_t j = l.partner[k];
      const int mi = p_.material[i], mj = p_.material[j];
      if (law.can_slide(pair, mi, mj)) o.sliding += l.sliding[k];  // frictionless contacts never count as sliding
      const double ov = p_.radius[i] + p_.radius[j] - std::sqrt((p_.x[i] - p_.x[j]).squaredNorm());
      o.elastic += law.stored_energy(pair, mi, mj, l.constants.data() + l.constant_stride * k, ov, l.history(k));
    }
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < walls; ++w) {
      if (!(wall_active_[i] >> w & 1)) continue;
      ++o.wall_contacts;
      const auto& wall = walls_[static_cast<std::size_t>(w)];
      const double ov = p_.radius[i] - (p_.x[i] - wall.point).dot(wall.normal);
      if (ov > 0)
        o.elastic += law.stored_energy(
            w, p_.material[i], 0,
            wall_constants_.data() + law.wall_constant_stride() * (walls * i + static_cast<std::size_t>(w)), ov,
            wall_history_.data() + law.wall_history_stride() * (walls * i + static_cast<std::size_t>(w)));
    }
  // The walls' forces and torques, summed in id order (reproducible).
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < walls; ++w) {
      if (!(wall_active_[i] >> w & 1)) continue;
      const auto wu = static_cast<std::size_t>(w);
      const auto& wall = walls_[wu];
      V f;
      for (int c = 0; c < D; ++c)
        f[c] = -wall_force_[static_cast<std::size_t>(D) * (walls * i + wu) + static_cast<std::size_t>(c)];
      const double dist = (p_.x[i] - wall.point).dot(wall.normal);
      // The wall's midpoint: its point plus half the box along the wall.
      V mid = wall.point;
      if (w == wall_bottom || w == wall_top)
        mid[0] += 0.5 * box_.width;
      else
        mid[1] += 0.5 * box_.height;
      if constexpr (D == 3)
        if (w != wall_back && w != wall_front) mid[2] += 0.5 * box_.depth;
      const V arm = (p_.x[i] - dist * wall.normal) - mid;
      for (int c = 0; c < D; ++c) o.wall_force[wu][static_cast<std::size_t>(c)] += f[c];
      if constexpr (D == 2) {
        o.wall_torque[wu][2] += arm[0] * f[1] - arm[1] * f[0];
      } else {
        o.wall_torque[wu][0] += arm[1] * f[2] - arm[2] * f[1];
        o.wall_torque[wu][1] += arm[2] * f[0] - arm[0] * f[2];
        o.wall_torque[wu][2] += arm[0] * f[1] - arm[1] * f[0];
      }
    }
  o.floor_y = box_.floor_y(st_.time);
  o.cycle = box_.shaking.cycle(st_.time);
  o.phase = box_.shaking.phase(st_.time);
  if (intruder_ >= 0) {
    o.has_intruder = true;
    o.intruder_x = p_.x[static_cast<std::size_t>(intruder_)][0];
    o.intruder_y = p_.x[static_cast<std::size_t>(intruder_)][1];
    if constexpr (D == 3) o.intruder_z = p_.x[static_cast<std::size_t>(intruder_)][2];
    o.intruder_height = (o.intruder_y - o.floor_y) / d_.mean_diameter;
  }
  o.energy = st_.energy;
  return o;
}

// FNV-1a over the bit patterns of x, v, angle and spin, in id order.
template <int D>
std::uint64_t SimulationT<D>::state_hash() const {
  require_current("state_hash");
  return particle_state_hash(p_);
}

template <int D>
std::uint64_t particle_state_hash(const Particles<D>& p) {
  Fnv1a h;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (int c = 0; c < D; ++c) h.f64(p.x[i][c]);
    for (int c = 0; c < D; ++c) h.f64(p.v[i][c]);
    if constexpr (D == 2) {
      h.f64(p.q[i]);
      h.f64(p.w[i]);
    } else {
      for (int c = 0; c < 3; ++c) h.f64(p.q[i][c]);
      for (int c = 0; c < 3; ++c) h.f64(p.w[i][c]);
      for (double c : p.orientation[i]) h.f64(c);
    }
  }
  return h.value();
}
template std::uint64_t particle_state_hash(const Particles<2>&);
template std::uint64_t particle_state_hash(const Particles<3>&);

template <int D>
bool SimulationT<D>::convection_due(long step, double time) const {
  if (field_.nx == 0 || time < box_.shaking.start_time) return false;
  if (step % cfg_.observe.convection_every != 0) return false;
  const double target = cfg_.observe.convection_phase;
  if (target >= 0) {
    const double ph = box_.shaking.phase(time);
    const double dph = d_.omega * d_.dt * static_cast<double>(cfg_.observe.convection_every) / (2 * pi);
    double diff = ph - target;
    diff -= std::floor(diff);
    if (diff >= dph) return false;  // only the first sample at or after the target phase
  }
  return true;
}

template <int D>
bool SimulationT<D>::samples_at(long step, double time) const {
  return convection_due(step, time) || strobe_due(time) || bed_due(time);
}

template <int D>
void SimulationT<D>::sample_convection() {
  if (!convection_due(st_.step, st_.time)) return;
  require_current("the convection sampler");
  const double floor = box_.floor_y(st_.time), vbox = box_.shaking.velocity(st_.time);
  for (std::size_t i = 0; i < p_.size(); ++i) {
    if (p_.type[i] != ParticleType::grain) continue;
    const int cx = static_cast<int>(std::floor(p_.x[i][0] / field_.dx));
    const int cy = static_cast<int>(std::floor((p_.x[i][1] - floor) / field_.dy));
    if (cx < 0 || cy < 0 || cx >= field_.nx || cy >= field_.ny) continue;
    const std::size_t c =
        static_cast<std::size_t>(cy) * static_cast<std::size_t>(field_.nx) + static_cast<std::size_t>(cx);
    field_.vx[c] += p_.v[i][0];
    field_.vy[c] += p_.v[i][1] - vbox;  // in the box frame
    field_.count[c] += 1.0;
  }
}

#define GRAINFLOW_INSTANTIATE(D)                                    \
  template void SimulationT<D>::accumulate_budget();                \
  template std::string SimulationT<D>::check_guards();              \
  template std::size_t SimulationT<D>::count_contacts() const;      \
  template Observables SimulationT<D>::observe() const;             \
  template std::uint64_t SimulationT<D>::state_hash() const;        \
  template void SimulationT<D>::sample_convection();                \
  template bool SimulationT<D>::convection_due(long, double) const; \
  template bool SimulationT<D>::samples_at(long, double) const;
GRAINFLOW_INSTANTIATE(2)
GRAINFLOW_INSTANTIATE(3)
#undef GRAINFLOW_INSTANTIATE

}  // namespace grainflow
