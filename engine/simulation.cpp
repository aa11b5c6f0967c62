// The stages of one timestep and the observables of a Simulation.
#include "engine/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "algorithms/contact_law.hpp"
#include "algorithms/integrators.hpp"
#include "algorithms/pair_contact.hpp"
#include "engine/kernels.hpp"
#include "engine/errors.hpp"
#include "engine/step_runner.hpp"

namespace grainflow {
namespace {

constexpr double pi = 3.14159265358979323846;
enum GuardBits : int { guard_nan = 1, guard_overlap = 2, guard_escape = 4 };

// Failure path only: keeps the lowest flagged particle (and its wall) for the message.
void atomic_min(std::atomic<std::uint64_t>& a, std::uint32_t particle, int wall) {
  const std::uint64_t v = (static_cast<std::uint64_t>(particle) << 8) | static_cast<std::uint64_t>(wall);
  std::uint64_t cur = a.load(std::memory_order_relaxed);
  while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

void atomic_max(std::atomic<double>& a, double v) {
  double cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

// The slot writer of the current list (energy terms when the budget is on).
SlotWriter slot_writer(PairList& l, const ContactParams& law, bool energy) {
  SlotWriter w{flat(l.spring_new), l.fn.data(), l.ft2.data(), l.sliding.data()};
  if (energy) {
    w.bud_dn = l.bud_dn.data();
    w.bud_ds = l.bud_ds.data();
    w.bud_ft = flat(l.bud_ft);
    w.bud_n = flat(l.bud_n);
  }
  w.kn = law.kn;
  w.kt = law.kt;
  return w;
}

StateArrays state_arrays(Particles<2>& p) {
  return {flat(p.x), flat(p.v), flat(p.d2), flat(p.d3), flat(p.d4), flat(p.d5),
          flat(p.q), flat(p.w), flat(p.q2), flat(p.q3), flat(p.q4), flat(p.q5)};
}

}  // namespace

Simulation::Simulation(const Config& cfg, Particles<2> particles) : cfg_(cfg), p_(std::move(particles)) {
  const std::size_t n = p_.size();
  box_.width = cfg_.box.width;
  box_.height = cfg_.box.height;
  box_.enabled = cfg_.box.walls;
  grain_ = static_cast<std::size_t>(cfg_.parallel.grain);

  // Time step from the collision time of the lightest pair.
  double m_min = 1e300, r_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    m_min = std::min(m_min, p_.mass[i]);
    r_sum += p_.radius[i];
    if (p_.type[i] == ParticleType::intruder && intruder_ < 0) intruder_ = static_cast<std::int32_t>(i);
  }
  const double r_mean = n ? r_sum / static_cast<double>(n) : 1.0;
  d_.mean_diameter = 2.0 * r_mean;
  d_.collision_time = collision_time(cfg_.material.grain.kn, 0.5 * m_min);
  d_.collision_time_wall = collision_time(cfg_.material.wall.kn, m_min);
  const double tc_min = std::min(d_.collision_time, d_.collision_time_wall);
  // The stiffest contact sets the step: the lightest pair, or the lightest grain on a stiffer wall.
  d_.dt = cfg_.simulation.dt > 0 ? cfg_.simulation.dt : cfg_.simulation.dt_fraction * tc_min;
  if (d_.dt > 0.2 * tc_min && !cfg_.simulation.allow_large_dt) {
    std::ostringstream os;
    // Name the key the user set: dt itself, or the fraction of t_c that gave it.
    if (cfg_.simulation.dt > 0)
      os << cfg_.source << ": key 'simulation.dt' = " << d_.dt;
    else
      os << cfg_.source << ": key 'simulation.dt_fraction' = " << cfg_.simulation.dt_fraction << " (dt = " << d_.dt << ")";
    os << ": above the stability limit t_c/5 = " << 0.2 * tc_min
       << " of the stiffest contact (set simulation.allow_large_dt = true to run anyway)";
    throw InputError(os.str());
  }
  d_.g = std::hypot(cfg_.gravity[0], cfg_.gravity[1]);
  const auto& sh = cfg_.shaking;
  d_.period = sh.period > 0 ? sh.period : static_cast<double>(sh.period_steps) * d_.dt;
  d_.omega = d_.period > 0 ? 2.0 * pi / d_.period : 0.0;
  if (sh.amplitude >= 0) {
    d_.amplitude = sh.amplitude;
    d_.gamma = d_.g > 0 ? d_.amplitude * d_.omega * d_.omega / d_.g : 0.0;
  } else {
    d_.gamma = sh.gamma;
    d_.amplitude = d_.omega > 0 ? sh.gamma * d_.g / (d_.omega * d_.omega) : 0.0;
  }
  box_.shaking.amplitude = d_.amplitude;
  box_.shaking.omega = d_.omega;
  box_.shaking.start_time = sh.start_time + static_cast<double>(sh.start_steps) * d_.dt;
  box_.shaking.start_angle = 2.0 * pi * sh.start_phase;
  d_.skin = cfg_.neighbours.skin >= 0 ? cfg_.neighbours.skin : 0.3 * r_mean;

  x_ref_ = p_.x;
  wall_spring_.assign(4 * n, Vec<2>::Zero());
  f_wall_.assign(n, Vec<2>::Zero());
  tau_wall_.assign(n, 0.0);
  wall_power_.assign(n, 0.0);
  wall_active_.assign(n, 0);
  gamma_wall_.resize(n);
  if (cfg_.simulation.energy_budget) {
    wall_bud_dn_.assign(4 * n, 0.0);
    wall_bud_ds_.assign(4 * n, 0.0);
    wall_bud_ft_.assign(4 * n, Vec<2>::Zero());
    wall_sliding_.assign(n, 0);
  }
  for (std::size_t i = 0; i < n; ++i) gamma_wall_[i] = normal_damping(cfg_.material.wall, p_.mass[i]);
  // All pairs keeps no reference positions, so it has no displacement bound for the list.
  wall_list_all_ = !cfg_.neighbours.wall_list || cfg_.simulation.detector == DetectorKind::all_pairs;
  if (!wall_list_all_) wall_list_.reserve(n);
  list_ = std::make_unique<PairList>();
  next_ = std::make_unique<PairList>();
  list_->row.assign(n + 1, 0);

  if (cfg_.observe.convection_nx > 0 && cfg_.observe.convection_ny > 0) {
    field_.nx = cfg_.observe.convection_nx;
    field_.ny = cfg_.observe.convection_ny;
    field_.dx = box_.width / field_.nx;
    field_.dy = box_.height / field_.ny;
    const std::size_t cells = static_cast<std::size_t>(field_.nx) * static_cast<std::size_t>(field_.ny);
    field_.vx.assign(cells, 0.0);
    field_.vy.assign(cells, 0.0);
    field_.count.assign(cells, 0.0);
  }

  try {
    kernels_ = &select_kernels(cfg_.parallel.simd);
  } catch (const std::runtime_error& e) {
    throw InputError(cfg_.source + ": " + e.what());
  }
  exec_ = make_executor(cfg_.parallel);
  runner_ = make_step_runner(*this, *exec_);
  if (cfg_.simulation.detector == DetectorKind::cells) grid_ = std::make_unique<CellGrid>(p_);
  exec_->execute([&] {
    if (cfg_.simulation.detector != DetectorKind::all_pairs) rebuild(d_.skin);
  });
  for (int w = 0; w < wall_count; ++w) walls_[w] = box_.wall(w, 0.0);
}

Simulation::~Simulation() = default;

void Simulation::step() {
  runner_->run_step();
  if (cfg_.simulation.energy_budget) accumulate_budget();
  std::swap(list_->spring_old, list_->spring_new);
  ++st_.step;
  ++st_.steps_since_rebuild;
  st_.time = static_cast<double>(st_.step) * d_.dt;
}

// The energy budget, consistent with velocity Verlet: a force F of step n+1 changes the kinetic
// energy over its two half kicks by exactly F . v_{n+1} dt, with v_{n+1} the corrected velocity.
// So each contact's dissipation is the work of its force on the relative motion at v_{n+1} minus
// the change of its stored elastic energy:
//   normal:     (fn - kn delta) (-v_rel . n) dt                  (damping and the repulsion clamp)
//   tangential: -ft . v_rel dt - kt/2 (|s_{n+1}|^2 - |s_n|^2)   (sliding when capped, else
//               tangential; includes the spring lost to re-projection and to opening contacts)
// and the wall work is F_wall . v_wall(t_{n+1}) dt. Serial, fixed order: reproducible. For Gear
// it is exact only to the order of the scheme. (Found and derived by the Brazil-nut study: the
// first version counted power at the predicted velocity and missed wall contacts.)
void Simulation::accumulate_budget() {
  const double dt = d_.dt;
  const auto& l = *list_;
  const std::uint32_t* __restrict row = l.row.data();
  const std::uint32_t* __restrict partner = l.partner.data();
  const std::uint8_t* __restrict active = l.active.data();
  const std::uint8_t* __restrict sliding = l.sliding.data();
  const double* __restrict bn = reinterpret_cast<const double*>(l.bud_n.data());
  const double* __restrict bft = reinterpret_cast<const double*>(l.bud_ft.data());
  const double* __restrict bdn = l.bud_dn.data();
  const double* __restrict bds = l.bud_ds.data();
  const double* __restrict v = reinterpret_cast<const double*>(p_.v.data());
  const double* __restrict w = p_.w.data();
  const double* __restrict r = p_.radius.data();
  double pn = 0, pt = 0, es = 0, pw = 0;
  for (std::size_t i = 0; i < p_.size(); ++i)
    for (std::uint32_t k = row[i]; k < row[i + 1]; ++k) {
      const std::uint32_t j = partner[k];
      // The relative velocity of the contact points (as contact_2d forms it).
      const double nx = bn[2 * k], ny = bn[2 * k + 1];
      const double spin = w[i] * r[i] + w[j] * r[j];
      const double vrx = (v[2 * i] - v[2 * j]) + spin * ny, vry = (v[2 * i + 1] - v[2 * j + 1]) - spin * nx;
      pn += bdn[k] * (-(vrx * nx + vry * ny)) * dt;
      const double t = -(bft[2 * k] * vrx + bft[2 * k + 1] * vry) * dt - bds[k];
      (active[k] && sliding[k] ? es : pt) += t;
    }
  // Wall terms: only candidates can have any (the others' terms are zero, update_wall_list).
  const std::size_t count = wall_list_all_ ? p_.size() : wall_list_.size();
  for (std::size_t c = 0; c < count; ++c) {
    const std::size_t i = wall_list_all_ ? c : wall_list_[c];
    pw += wall_power_[i] * dt;
    for (int wi = 0; wi < wall_count; ++wi) {
      if (!box_.enabled[wi]) continue;
      const std::size_t a = 4 * i + static_cast<std::size_t>(wi);
      const Wall<2>& wall = walls_[wi];
      const double nx = wall.normal.x(), ny = wall.normal.y(), spin = w[i] * r[i];
      const double vrx = (v[2 * i] - wall.velocity.x()) + spin * ny, vry = (v[2 * i + 1] - wall.velocity.y()) - spin * nx;
      pn += wall_bud_dn_[a] * (-(vrx * nx + vry * ny)) * dt;
      const double t = -(wall_bud_ft_[a].x() * vrx + wall_bud_ft_[a].y() * vry) * dt - wall_bud_ds_[a];
      ((wall_sliding_[i] >> wi & 1) ? es : pt) += t;
    }
  }
  st_.energy.normal_damping += pn;
  st_.energy.tangential_damping += pt;
  st_.energy.sliding += es;
  st_.energy.wall_work += pw;
}

void Simulation::run_stage(Stage s) {
  const auto t0 = std::chrono::steady_clock::now();
  switch (s) {
    case Stage::walls: stage_walls(); break;
    case Stage::predict: stage_predict(); break;
    case Stage::neighbours: stage_neighbours(); break;
    case Stage::detect: stage_detect(); break;
    case Stage::forces: stage_forces(); break;
    case Stage::wall_forces: stage_wall_forces(); break;
    case Stage::correct: stage_correct(); break;
    default: break;
  }
  stage_seconds_[static_cast<int>(s)] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Simulation::stage_walls() {
  const double t_next = static_cast<double>(st_.step + 1) * d_.dt;
  for (int w = 0; w < wall_count; ++w) walls_[w] = box_.wall(w, t_next);
}

// The predictor, and the neighbour check's largest displacement since the last rebuild, taken
// while the positions are in cache (stage_neighbours reads it).
void Simulation::stage_predict() {
  PredictArgs a{};
  a.s = state_arrays(p_);
  a.x_ref = cfg_.simulation.detector != DetectorKind::all_pairs ? flat(x_ref_) : nullptr;
  a.dt = d_.dt;
  a.gear = cfg_.simulation.integrator == IntegratorKind::gear;
  constexpr double none = -std::numeric_limits<double>::infinity();
  for (auto& d : disp_box_) d.store(none, std::memory_order_relaxed);
  disp_bad_.store(false, std::memory_order_relaxed);
  const auto kernel = kernels_->predict;
  exec_->for_blocks(p_.size(), grain_, site_predict, [&](std::size_t b, std::size_t e) {
    const double inf = std::numeric_limits<double>::infinity();
    double box[5] = {inf, -inf, inf, -inf, 0.0};
    kernel(a, b, e, box);
    if (!a.x_ref) return;
    if (!(std::isfinite(box[0]) && std::isfinite(box[1]) && std::isfinite(box[2]) && std::isfinite(box[3])))
      disp_bad_.store(true, std::memory_order_relaxed);
    atomic_max(disp_box_[0], -box[0]);
    atomic_max(disp_box_[1], box[1]);
    atomic_max(disp_box_[2], -box[2]);
    atomic_max(disp_box_[3], box[3]);
    atomic_max(disp_box_[4], box[4]);
  });
}

void Simulation::rebuild(double skin) {
  auto& next = *next_;
  if (grid_) grid_->build_pairs(p_, skin, cfg_.neighbours.insertion, *exec_, grain_, next);
  else build_all_pairs(p_, skin, *exec_, grain_, next);
  next.size_slots(cfg_.simulation.energy_budget, cfg_.parallel.force_mode == ForceMode::slots);
  merge_history(*list_, next, *exec_, grain_);
  set_damping(next);
  build_adjacency(next, *exec_, grain_, cfg_.parallel.force_mode == ForceMode::pair_twice);
  std::swap(list_, next_);
  if (skin > 0) {
    exec_->for_blocks(p_.size(), grain_, site_displacement, [&](std::size_t b, std::size_t e) {
      std::copy(p_.x.begin() + static_cast<long>(b), p_.x.begin() + static_cast<long>(e), x_ref_.begin() + static_cast<long>(b));
    });
    st_.steps_since_rebuild = 0;
    ++st_.rebuilds;
  }
  wall_list_stale_ = true;
}

void Simulation::set_damping(PairList& l) {
  const ContactParams& law = cfg_.material.grain;
  exec_->for_blocks(p_.size(), grain_, site_merge, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i)
      for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
        const double mi = p_.mass[i], mj = p_.mass[l.partner[k]];
        l.gamma[k] = normal_damping(law, mi * mj / (mi + mj));
      }
  });
}

void Simulation::stage_neighbours() {
  if (cfg_.simulation.detector == DetectorKind::all_pairs || p_.size() == 0) return;
  // The candidate list stays valid while no pair has approached by a skin: with a common
  // vector c and every grain within R of it, |dx_i - dx_j| <= 2R. c = 0 is the classic check
  // (R = the largest displacement); the default also tries c at the centre of the
  // displacements' bounding box and keeps the smaller R, so a bed that moves with its shaken
  // box, or flies as a whole, does not rebuild for that motion alone. Either choice gives the same contacts and bit-identical
  // results (only when the list is rebuilt changes; open candidates add nothing).
  const double lo_x = -disp_box_[0].load(), hi_x = disp_box_[1].load();
  const double lo_y = -disp_box_[2].load(), hi_y = disp_box_[3].load();
  // R about c = 0 is the largest displacement itself; the smaller of the two R wins.
  double reach = std::sqrt(disp_box_[4].load());
  drift_ = Vec<2>::Zero();
  const double reach_drift = 0.5 * std::hypot(hi_x - lo_x, hi_y - lo_y);
  if (cfg_.neighbours.drift && reach_drift < reach) {
    drift_ = Vec<2>(0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y));
    reach = reach_drift;
  }
  const long every = cfg_.neighbours.rebuild_every;
  if (disp_bad_.load() || !(2.0 * reach < d_.skin) || (every > 0 && st_.steps_since_rebuild >= every)) {
    rebuild(d_.skin);
    drift_ = Vec<2>::Zero();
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
// the list was built. Serial: O(N) at builds only.
void Simulation::update_wall_list() {
  if (wall_list_all_) return;
  const double t_next = static_cast<double>(st_.step + 1) * d_.dt;
  std::array<Wall<2>, wall_count> wl{};
  std::array<double, wall_count> off{};
  bool need = wall_list_stale_;
  for (int w = 0; w < wall_count; ++w) {
    if (!box_.enabled[w]) continue;
    wl[w] = box_.wall(w, t_next);
    off[w] = wl[w].point.dot(wl[w].normal);
    const double rel = (off[w] - wall_ref_offset_[w]) - (drift_ - wall_ref_drift_).dot(wl[w].normal);
    need |= !(std::abs(rel) < 0.5 * d_.skin);
  }
  if (!need) return;
  const double margin = 1.5 * d_.skin;
  const bool energy = cfg_.simulation.energy_budget;
  wall_list_.clear();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    bool near = wall_active_[i] != 0;
    for (int w = 0; w < wall_count && !near; ++w)
      near = box_.enabled[w] && !((p_.x[i] - wl[w].point).dot(wl[w].normal) - p_.radius[i] >= margin);
    if (near) wall_list_.push_back(static_cast<std::uint32_t>(i));
    else if (energy) {
      // Its last evaluation released any spring (and booked it); from now on it books nothing.
      for (std::size_t a = 4 * i; a < 4 * i + 4; ++a) {
        wall_bud_dn_[a] = 0.0;
        wall_bud_ds_[a] = 0.0;
        wall_bud_ft_[a] = Vec<2>::Zero();
      }
    }
  }
  wall_ref_offset_ = off;
  wall_ref_drift_ = drift_;
  wall_list_stale_ = false;
}

void Simulation::stage_detect() {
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

void Simulation::stage_forces() {
  if (cfg_.parallel.force_mode == ForceMode::pair_twice) {
    forces_pair_twice();
  } else {
    forces_slots();
  }
}

// A particle's contact force is U + L: U sums the pairs in which it is the higher id, L those in
// which it is the lower id, each in ascending partner id. Both force modes form exactly these
// sums, so they agree bit for bit whatever the backend and thread count.

// The paper's way: each particle's loop computes its own action and reaction, so every contact
// is evaluated twice and no two tasks write the same particle. The lower id owns the history.
void Simulation::forces_pair_twice() {
  auto& l = *list_;
  const ContactParams& law = cfg_.material.grain;
  const double dt = d_.dt;
  const PairInputs in(p_);
  const SlotWriter out = slot_writer(l, law, cfg_.simulation.energy_budget);
  exec_->for_blocks(p_.size(), grain_, site_forces, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      double fux = 0.0, fuy = 0.0, flx = 0.0, fly = 0.0, tu = 0.0, tl = 0.0;
      for (std::uint32_t a = l.adj_row[i]; a < l.adj_row[i + 1]; ++a) {
        const std::uint32_t j = l.adj_partner[a], k = l.adj_slot[a];
        const bool lower = i < j;
        if (!l.active[k]) {
          if (lower) out.open(k, l.spring_old[k].x(), l.spring_old[k].y());
          continue;
        }
        const std::size_t lo = lower ? i : j, hi = lower ? j : i;
        const double dx = in.x[2 * lo] - in.x[2 * hi], dy = in.x[2 * lo + 1] - in.x[2 * hi + 1];
        const double dist = std::sqrt(dx * dx + dy * dy);
        const PairResult pe =
            pair_contact(in, law, l.gamma[k], lo, hi, dx, dy, dist, l.spring_old[k].x(), l.spring_old[k].y(), dt);
        if (lower) {
          flx += pe.c.fx;
          fly += pe.c.fy;
          tl += pe.tau_lo;
          out.contact(k, pe, l.spring_old[k].x(), l.spring_old[k].y());
        } else {
          fux += -pe.c.fx;
          fuy += -pe.c.fy;
          tu += pe.tau_hi;
        }
      }
      p_.f[i] = Vec<2>(fux + flx, fuy + fly);
      p_.tau[i] = tu + tl;
    }
  });
}

// Slots: each contact evaluated once; the lower id sums it at once (L, into p.f), the higher id
// gathers it from the slot in stage_correct (U). An open slot holds +0 force and -0 torque,
// which leave the gather's sums bit-for-bit unchanged, so the gather needs no branch. The
// contact test is fused in (the pair-twice mode has it in stage_detect; same test). The loop
// itself is kernels_->slot_forces (engine/kernels.cpp).
void Simulation::forces_slots() {
  auto& l = *list_;
  SlotForceArgs a{};
  a.x = flat(p_.x);
  a.v = flat(p_.v);
  a.w = p_.w.data();
  a.r = p_.radius.data();
  a.row = l.row.data();
  a.partner = l.partner.data();
  a.gamma = l.gamma.data();
  a.s_old = flat(l.spring_old);
  a.force = flat(l.force);
  a.tau_hi = l.tau_hi.data();
  a.active = l.active.data();
  a.pf = flat(p_.f);
  a.pt = p_.tau.data();
  a.out = slot_writer(l, cfg_.material.grain, cfg_.simulation.energy_budget);
  a.law = cfg_.material.grain;
  a.dt = d_.dt;
  a.max_overlap = cfg_.simulation.max_overlap;
  const auto kernel = kernels_->slot_forces;
  exec_->for_blocks(p_.size(), grain_, site_forces, [&](std::size_t b, std::size_t e) {
    if (kernel(a, b, e)) guard_flag_.fetch_or(guard_overlap, std::memory_order_relaxed);
  });
}

void Simulation::stage_wall_forces() {
  const ContactParams& law = cfg_.material.wall;
  const double dt = d_.dt;
  const double max_overlap = cfg_.simulation.max_overlap;
  const bool energy = cfg_.simulation.energy_budget;
  int enabled[wall_count];
  int nw = 0;
  for (int w = 0; w < wall_count; ++w)
    if (box_.enabled[w]) enabled[nw++] = w;
  const bool all = wall_list_all_;
  const std::size_t count = all ? p_.size() : wall_list_.size();
  exec_->for_blocks(count, grain_, site_wall_forces, [&](std::size_t b, std::size_t e) {
    int flags = 0;
    for (std::size_t c = b; c < e; ++c) {
      const std::size_t i = all ? c : wall_list_[c];
      Vec<2> f = Vec<2>::Zero();
      double tau = 0.0, power = 0.0;
      std::uint8_t touching = 0, slides = 0;
      const double r = p_.radius[i];
      for (int a = 0; a < nw; ++a) {
        const int w = enabled[a];
        const Wall<2>& wall = walls_[w];
        Vec<2>& spring = wall_spring_[4 * i + static_cast<std::size_t>(w)];
        const double dist = (p_.x[i] - wall.point).dot(wall.normal);
        const double delta = r - dist;
        const std::size_t slot = 4 * i + static_cast<std::size_t>(w);
        if (!(delta > 0.0)) {
          if (energy) {
            wall_bud_dn_[slot] = 0.0;
            wall_bud_ft_[slot] = Vec<2>::Zero();
            wall_bud_ds_[slot] = -0.5 * law.kt * spring.squaredNorm();
          }
          spring = Vec<2>::Zero();
          continue;
        }
        if (delta > max_overlap * r) {
          flags |= dist < 0 ? guard_escape : guard_overlap;
          if (dist < 0) atomic_min(guard_escaped_, static_cast<std::uint32_t>(i), w);
        }
        const double nx = wall.normal.x(), ny = wall.normal.y();
        const Contact2 c = contact_2d(law, gamma_wall_[i], nx, ny, delta, p_.v[i].x() - wall.velocity.x(),
                                      p_.v[i].y() - wall.velocity.y(), p_.w[i] * r, spring.x(), spring.y(), dt);
        if (energy) {
          wall_bud_dn_[slot] = c.fn - law.kn * delta;
          wall_bud_ft_[slot] = Vec<2>(c.ftx, c.fty);
          wall_bud_ds_[slot] = 0.5 * law.kt * ((c.sx * c.sx + c.sy * c.sy) - spring.squaredNorm());
          if (c.sliding) slides |= static_cast<std::uint8_t>(1u << w);
        }
        spring = Vec<2>(c.sx, c.sy);
        const Vec<2> fc(c.fx, c.fy);
        f += fc;
        tau += -(r * contact_torque_factor(nx, ny, c));
        power += fc.dot(wall.velocity);
        touching |= static_cast<std::uint8_t>(1u << w);
      }
      f_wall_[i] = f;
      tau_wall_[i] = tau;
      wall_power_[i] = power;
      wall_active_[i] = touching;
      if (energy) wall_sliding_[i] = slides;
    }
    if (flags) guard_flag_.fetch_or(flags, std::memory_order_relaxed);
  });
}

// One pass per particle: gather U (slots mode), add walls and gravity, correct, check
// (kernels_->correct, engine/kernels.cpp).
void Simulation::stage_correct() {
  CorrectArgs a{};
  const bool gather = cfg_.parallel.force_mode == ForceMode::slots;
  a.in_row = list_->in_row.data();
  a.in_slot = list_->in_slot.data();
  a.slot_f = gather ? flat(list_->force) : nullptr;
  a.slot_t = gather ? list_->tau_hi.data() : nullptr;
  a.f_wall = flat(f_wall_);
  a.tau_wall = tau_wall_.data();
  a.mass = p_.mass.data();
  a.inv_mass = p_.inv_mass.data();
  a.inv_inertia = p_.inv_inertia.data();
  a.pf = flat(p_.f);
  a.pt = p_.tau.data();
  a.s = state_arrays(p_);
  a.gx = cfg_.gravity[0];
  a.gy = cfg_.gravity[1];
  a.dt = d_.dt;
  a.gear = cfg_.simulation.integrator == IntegratorKind::gear;
  const auto kernel = kernels_->correct;
  exec_->for_blocks(p_.size(), grain_, site_correct, [&](std::size_t b, std::size_t e) {
    if (kernel(a, b, e)) guard_flag_.fetch_or(guard_nan, std::memory_order_relaxed);
  });
}

const char* Simulation::kernels_name() const { return kernels_->name; }

std::string Simulation::check_guards() {
  const int flags = guard_flag_.load();
  if (!flags) return {};
  std::ostringstream os;
  os << "step " << st_.step << ": ";
  const std::size_t n = p_.size();
  if (flags & guard_nan) {
    for (std::size_t i = 0; i < n; ++i)
      if (!(std::isfinite(p_.x[i].x()) && std::isfinite(p_.x[i].y()) && std::isfinite(p_.v[i].x()) &&
            std::isfinite(p_.v[i].y()) && std::isfinite(p_.w[i]))) {
        os << "particle " << i << " has a non-finite state (likely cause: time step too large for k_n)";
        return os.str();
      }
  }
  if (flags & guard_escape) {
    // The particle the wall kernel flagged at its predicted position (the corrector may have
    // moved it back since).
    const std::uint64_t e = guard_escaped_.load();
    if (e != ~std::uint64_t{0}) {
      const std::size_t i = static_cast<std::size_t>(e >> 8);
      os << "particle " << i << " escaped the box through wall " << (e & 0xff) << " at (" << p_.x[i].x() << ", "
         << p_.x[i].y() << ") (likely cause: time step too large or walls too soft)";
      return os.str();
    }
    for (std::size_t i = 0; i < n; ++i)
      for (int w = 0; w < wall_count; ++w)
        if (box_.enabled[w] && (p_.x[i] - walls_[w].point).dot(walls_[w].normal) < 0) {
          os << "particle " << i << " escaped the box through wall " << w << " at (" << p_.x[i].x() << ", "
             << p_.x[i].y() << ") (likely cause: time step too large or walls too soft)";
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
    for (int w = 0; w < wall_count; ++w) {
      if (!box_.enabled[w]) continue;
      const double ov = p_.radius[i] - (p_.x[i] - walls_[w].point).dot(walls_[w].normal);
      if (ov > cfg_.simulation.max_overlap * p_.radius[i]) {
        os << ": particle " << i << " overlaps wall " << w << " by " << ov;
        return os.str();
      }
    }
  return os.str();
}

std::size_t Simulation::count_contacts() const {
  std::size_t c = 0;
  for (std::size_t k = 0; k < list_->slots(); ++k) c += list_->active[k];
  return c;
}

Observables Simulation::observe() {
  Observables o;
  o.step = st_.step;
  o.time = st_.time;
  const Vec<2> g(cfg_.gravity[0], cfg_.gravity[1]);
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    o.kinetic += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() + 0.5 * p_.inertia[i] * p_.w[i] * p_.w[i];
    o.potential -= p_.mass[i] * g.dot(p_.x[i]);
  }
  const auto& l = *list_;
  const auto& gl = cfg_.material.grain;
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      if (!l.active[k]) continue;
      ++o.contacts;
      o.sliding += l.sliding[k];
      const std::uint32_t j = l.partner[k];
      const double ov = p_.radius[i] + p_.radius[j] - std::sqrt((p_.x[i] - p_.x[j]).squaredNorm());
      o.elastic += 0.5 * gl.kn * ov * ov + 0.5 * gl.kt * l.spring_old[k].squaredNorm();
    }
  const auto& wl = cfg_.material.wall;
  for (std::size_t i = 0; i < n; ++i)
    for (int w = 0; w < wall_count; ++w) {
      if (!(wall_active_[i] >> w & 1)) continue;
      ++o.wall_contacts;
      const double ov = p_.radius[i] - (p_.x[i] - walls_[w].point).dot(walls_[w].normal);
      if (ov > 0) o.elastic += 0.5 * wl.kn * ov * ov + 0.5 * wl.kt * wall_spring_[4 * i + static_cast<std::size_t>(w)].squaredNorm();
    }
  o.floor_y = box_.floor_y(st_.time);
  o.cycle = box_.shaking.cycle(st_.time);
  o.phase = box_.shaking.phase(st_.time);
  if (intruder_ >= 0) {
    o.has_intruder = true;
    o.intruder_x = p_.x[static_cast<std::size_t>(intruder_)].x();
    o.intruder_y = p_.x[static_cast<std::size_t>(intruder_)].y();
    o.intruder_height = (o.intruder_y - o.floor_y) / d_.mean_diameter;
  }
  o.energy = st_.energy;
  return o;
}

std::uint64_t Simulation::state_hash() const {
  // FNV-1a over the bit patterns of x, v, angle and spin, in id order.
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    for (int b = 0; b < 8; ++b) {
      h ^= (bits >> (8 * b)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  for (std::size_t i = 0; i < p_.size(); ++i) {
    mix(p_.x[i].x());
    mix(p_.x[i].y());
    mix(p_.v[i].x());
    mix(p_.v[i].y());
    mix(p_.q[i]);
    mix(p_.w[i]);
  }
  return h;
}

void Simulation::sample_convection() {
  if (field_.nx == 0 || st_.time < box_.shaking.start_time) return;
  if (st_.step % cfg_.observe.convection_every != 0) return;
  const double target = cfg_.observe.convection_phase;
  if (target >= 0) {
    const double ph = box_.shaking.phase(st_.time);
    const double dph = d_.omega * d_.dt * static_cast<double>(cfg_.observe.convection_every) / (2 * pi);
    double diff = ph - target;
    diff -= std::floor(diff);
    if (diff >= dph) return;  // only the first sample at or after the target phase
  }
  const double floor = box_.floor_y(st_.time), vbox = box_.shaking.velocity(st_.time);
  for (std::size_t i = 0; i < p_.size(); ++i) {
    if (p_.type[i] != ParticleType::grain) continue;
    const int cx = static_cast<int>(std::floor(p_.x[i].x() / field_.dx));
    const int cy = static_cast<int>(std::floor((p_.x[i].y() - floor) / field_.dy));
    if (cx < 0 || cy < 0 || cx >= field_.nx || cy >= field_.ny) continue;
    const std::size_t c = static_cast<std::size_t>(cy) * static_cast<std::size_t>(field_.nx) + static_cast<std::size_t>(cx);
    field_.vx[c] += p_.v[i].x();
    field_.vy[c] += p_.v[i].y() - vbox;  // in the box frame
    field_.count[c] += 1.0;
  }
}

void Simulation::after_restore() {
  set_damping(*list_);
  build_adjacency(*list_, *exec_, grain_, cfg_.parallel.force_mode == ForceMode::pair_twice);
  wall_list_stale_ = true;
  list_->spring_new.resize(list_->slots());
  st_.time = static_cast<double>(st_.step) * d_.dt;
  for (int w = 0; w < wall_count; ++w) walls_[w] = box_.wall(w, st_.time);
}

io::Frame Simulation::frame() {
  io::Frame fr;
  fr.step = st_.step;
  fr.time = st_.time;
  const std::size_t n = p_.size();
  auto& g = fr.grains;
  g.id.resize(n);
  g.position.resize(n);
  g.radius = p_.radius;
  g.velocity.resize(n);
  g.angular_velocity.resize(n);
  g.force.resize(n);
  g.coordination.assign(n, 0);
  g.type.resize(n);
  const auto& l = *list_;
  for (std::size_t i = 0; i < n; ++i) {
    g.id[i] = static_cast<std::int64_t>(i);
    g.position[i] = {p_.x[i].x(), p_.x[i].y(), 0.0};
    g.velocity[i] = {p_.v[i].x(), p_.v[i].y(), 0.0};
    g.angular_velocity[i] = {0.0, 0.0, p_.w[i]};
    g.force[i] = {p_.f[i].x(), p_.f[i].y(), 0.0};
    g.type[i] = static_cast<std::uint8_t>(p_.type[i]);
    g.coordination[i] = __builtin_popcount(wall_active_[i]);
  }
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      if (!l.active[k]) continue;
      const std::uint32_t j = l.partner[k];
      ++g.coordination[i];
      ++g.coordination[j];
      fr.contacts.i.push_back(static_cast<std::int32_t>(i));
      fr.contacts.j.push_back(static_cast<std::int32_t>(j));
      fr.contacts.normal_force.push_back(l.fn[k]);
      fr.contacts.tangential_force.push_back(std::sqrt(l.ft2[k]));
      fr.contacts.overlap.push_back(p_.radius[i] + p_.radius[j] - std::sqrt((p_.x[i] - p_.x[j]).squaredNorm()));
      fr.contacts.sliding.push_back(l.sliding[k]);
    }
  const double y0 = box_.floor_y(st_.time), w = box_.width, h = box_.height;
  auto seg = [&](int id, double ax, double ay, double bx, double by) {
    fr.box.a.push_back({ax, ay, 0.0});
    fr.box.b.push_back({bx, by, 0.0});
    fr.box.wall.push_back(id);
  };
  if (box_.enabled[wall_bottom]) seg(wall_bottom, 0, y0, w, y0);
  if (box_.enabled[wall_top]) seg(wall_top, 0, y0 + h, w, y0 + h);
  if (box_.enabled[wall_left]) seg(wall_left, 0, y0, 0, y0 + h);
  if (box_.enabled[wall_right]) seg(wall_right, w, y0, w, y0 + h);
  return fr;
}

std::string Simulation::describe() const {
  std::ostringstream os;
  os.precision(6);
  os << "grainflow: " << p_.size() << " particles, dt=" << d_.dt << ", t_c=" << d_.collision_time
     << " (dt = t_c/" << d_.collision_time / d_.dt << "), A=" << d_.amplitude << ", omega=" << d_.omega
     << ", Gamma=" << d_.gamma << ", g=" << d_.g << ", A/d=" << d_.amplitude / d_.mean_diameter
     << ", period=" << d_.period << " (" << (d_.dt > 0 ? d_.period / d_.dt : 0) << " steps), skin=" << d_.skin
     << ", detector=" << to_string(cfg_.simulation.detector) << ", integrator=" << to_string(cfg_.simulation.integrator)
     << ", backend=" << to_string(cfg_.parallel.backend) << " x" << cfg_.parallel.threads << ", simd=" << kernels_->name;
  return os.str();
}

}  // namespace grainflow
