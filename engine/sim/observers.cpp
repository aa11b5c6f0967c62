// The observers of a Simulation: observables (energies asked of the law), the energy budget,
// the convection field, the state hash, the contact count and the run-time guards. None of
// them changes the state.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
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
                       double lever, double* __restrict sums) {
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
    // The lever arms of the law's contact point (kernels_impl.hpp): r - delta/2 (or r).
    const double ai = r[i] - lever * bdl[k], aj = r[j] - lever * bdl[k];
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

// The energy budget's per-step sums are exact: each grain's pair terms (its own row's pairs in
// slot order) and its wall terms (in wall order), in doubles as before, are converted to fixed point,
// 2^-64 units in an __int128, and those are added exactly. So the step's totals do not depend on
// the order of the grains' additions: the same bits on every backend and thread count, and for a
// decomposed run, whose domains each add their own grains' terms (DomainHooks::sum_exact). A
// grain's term below 2^-64 (5e-20) in magnitude is dropped (truncated toward zero, the same way
// everywhere); the range is +-2^62 (4.6e18) per grain and step. A non-finite term makes the total
// NaN (the run's guards stop it at that step).
namespace {
constexpr double fixed_scale = 0x1p64;
inline __int128 to_fixed(double x, bool& bad) {
  if (!(std::abs(x) < 0x1p62)) {
    bad = true;
    return 0;
  }
  // |x| 2^64 = hi 2^64 + lo with hi = floor(|x|) and lo = (|x| - hi) 2^64 in [0, 2^64): |x| - hi is
  // exact (the bits of |x| below the point) and below 1, the scaling exact; lo truncated. Then the
  // sign (truncation toward zero either way).
  const double a = std::abs(x);
  const double hi = std::floor(a);
  const auto h = static_cast<std::uint64_t>(hi);
  const auto l = static_cast<std::uint64_t>((a - hi) * fixed_scale);
  const auto v = static_cast<__int128>((static_cast<unsigned __int128>(h) << 64) | l);
  return x < 0 ? -v : v;
}
inline double from_fixed(__int128 v) { return static_cast<double>(v) / fixed_scale; }
}  // namespace

template <int D>
void SimulationT<D>::accumulate_budget() {
  constexpr int RD = rot_dofs<D>;
  constexpr int terms = 5;  // normal, tangential, sliding, rolling, wall work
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
  // (A decomposed run's ghosts get their owners' first; nothing else reads a ghost's velocity.)
  if (hooks_) hooks_->share_velocities(ahead_ ? flat(v_seen_) : flat(p_.v), ahead_ ? flat(w_seen_) : flat(p_.w));
  const double* __restrict v = ahead_ ? flat(v_seen_) : flat(p_.v);
  const double* __restrict w = ahead_ ? flat(w_seen_) : flat(p_.w);
  const double* __restrict r = p_.radius.data();
  const bool radius_lever = cfg_.material.lever_arm == LeverArm::radius;
  const double lever = radius_lever ? 0.0 : 0.5;
  const double* __restrict bdr = l.rolling_budget ? l.bud_dr.data() : nullptr;
  const std::uint8_t* own = hooks_ ? hooks_->owned() : nullptr;
  const std::size_t np = p_.size();
  // One grain's wall terms, added to sums (normal, tangential, sliding, rolling, wall work).
  auto wall_terms = [&](std::size_t i, double* sums) {
    sums[4] += wall_power_[i] * dt;
    const std::int64_t row = wall_row_of(i);
    if (row < 0) return;  // no wall candidate: no wall terms
    for (int wi = 0; wi < walls; ++wi) {
      if (!box_.enabled[static_cast<std::size_t>(wi)]) continue;
      const std::size_t a = walls * static_cast<std::size_t>(row) + static_cast<std::size_t>(wi);
      const Wall<D>& wall = walls_[static_cast<std::size_t>(wi)];
      double n[D], dv[D], spin[RD], vr[D], ft[D];
      for (int k = 0; k < D; ++k) {
        n[k] = wall.normal[k];
        dv[k] = v[D * i + k] - wall.velocity[k];
        ft[k] = wall_bud_ft_[a][k];
      }
      // Centre to the contact point on the wall (or the radius, material.lever_arm).
      const double arm = radius_lever ? r[i] : r[i] - wall_bud_delta_[a];
      for (int k = 0; k < RD; ++k) spin[k] = w[RD * i + k] * arm;
      budget_rel_velocity<D>(n, dv, spin, vr);
      sums[0] += wall_bud_dn_[a] * (-budget_dot<D>(vr, n)) * dt;
      const double t = -budget_dot<D>(ft, vr) * dt - wall_bud_ds_[a];
      sums[(wall_sliding_[i] >> wi & 1) ? 2 : 1] += t;
      if (!wall_bud_dr_.empty()) sums[3] += wall_bud_dr_[a];
    }
  };
  // In parallel over fixed chunks of budget_chunk grains, each an exact sum.
  const std::size_t chunks = (np + budget_chunk - 1) / budget_chunk;
  __int128* __restrict partial = budget_partial_.data();
  std::atomic<bool> bad{false};
  exec_->execute([&] {
    exec_->for_blocks(chunks, 1, site_reduce, [&](std::size_t cb, std::size_t ce) {
      bool chunk_bad = false;
      for (std::size_t ch = cb; ch < ce; ++ch) {
        __int128 acc[terms] = {0, 0, 0, 0, 0};
        const std::size_t i1 = std::min(np, (ch + 1) * budget_chunk);
        for (std::size_t i = ch * budget_chunk; i < i1; ++i) {
          if (own && !own[i]) continue;
          double sums[terms] = {0, 0, 0, 0, 0};
          budget_row<D>(i, row[i], row[i + 1], partner, active, sliding, bn, bft, bdn, bds, bdl, bdr, v, w, r, dt,
                        lever, sums);
          for (int q = 0; q < terms; ++q) acc[q] += to_fixed(sums[q], chunk_bad);
        }
        for (int q = 0; q < terms; ++q) partial[terms * ch + q] = acc[q];
      }
      if (chunk_bad) bad.store(true, std::memory_order_relaxed);
    });
  });
  __int128 total[terms] = {0, 0, 0, 0, 0};
  for (std::size_t ch = 0; ch < chunks; ++ch)
    for (int q = 0; q < terms; ++q) total[q] += partial[terms * ch + q];
  // Wall terms: only candidates can have any (the others' are zero, update_wall_list); each
  // grain's, in wall order, one more exact addend.
  bool wall_bad = false;
  const std::size_t count = wall_list_all_ ? np : wall_list_.size();
  for (std::size_t c = 0; c < count; ++c) {
    const std::size_t i = wall_list_all_ ? c : wall_list_[c];
    if (own && !own[i]) continue;
    double sums[terms] = {0, 0, 0, 0, 0};
    wall_terms(i, sums);
    for (int q = 0; q < terms; ++q) total[q] += to_fixed(sums[q], wall_bad);
  }
  if (wall_bad) bad.store(true);
  if (hooks_) {  // every domain's sums, added exactly (and the non-finite flag, as a count)
    std::int64_t words[2 * terms + 1];
    for (int q = 0; q < terms; ++q) {
      const auto u = static_cast<unsigned __int128>(total[q]);
      words[2 * q] = static_cast<std::int64_t>(static_cast<std::uint64_t>(u >> 64));
      words[2 * q + 1] = static_cast<std::int64_t>(static_cast<std::uint64_t>(u));
    }
    words[2 * terms] = bad.load() ? 1 : 0;
    hooks_->sum_exact(words, 2 * terms + 1);
    for (int q = 0; q < terms; ++q)
      total[q] =
          static_cast<__int128>((static_cast<unsigned __int128>(static_cast<std::uint64_t>(words[2 * q])) << 64) |
                                static_cast<std::uint64_t>(words[2 * q + 1]));
    if (words[2 * terms] > 0) bad.store(true);
  }
  double add[terms];
  for (int q = 0; q < terms; ++q) add[q] = bad.load() ? std::numeric_limits<double>::quiet_NaN() : from_fixed(total[q]);
  st_.energy.normal_damping += add[0];
  st_.energy.tangential_damping += add[1];
  st_.energy.sliding += add[2];
  st_.energy.rolling += add[3];
  st_.energy.wall_work += add[4];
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
  std::vector<double> own_constants(law.wall_constant_stride());
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < walls; ++w) {
      if (!(wall_active_[i] >> w & 1)) continue;
      ++o.wall_contacts;
      const auto& wall = walls_[static_cast<std::size_t>(w)];
      const double ov = p_.radius[i] - (p_.x[i] - wall.point).dot(wall.normal);
      if (!(ov > 0)) continue;
      // (A contact is a candidate's, with its row; the constants of another are computed.)
      const std::int64_t row = wall_row_of(i);
      const double* cst = own_constants.data();
      if (row >= 0)
        cst = wall_constants_.data() +
              law.wall_constant_stride() * (walls * static_cast<std::size_t>(row) + static_cast<std::size_t>(w));
      else
        law.pair_constants(w, p_.material[i], p_.mass[i], p_.radius[i], own_constants.data());
      o.elastic += law.stored_energy(w, p_.material[i], 0, cst, ov,
                                     wall_history_of(i) + law.wall_history_stride() * static_cast<std::size_t>(w));
    }
  // The walls' forces and torques, summed in id order (reproducible).
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < walls; ++w) {
      if (!(wall_active_[i] >> w & 1)) continue;
      const auto wu = static_cast<std::size_t>(w);
      const auto& wall = walls_[wu];
      const double* fi = wall_force_of(i);
      V f;
      for (int c = 0; c < D; ++c) f[c] = -fi[static_cast<std::size_t>(D) * wu + static_cast<std::size_t>(c)];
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
