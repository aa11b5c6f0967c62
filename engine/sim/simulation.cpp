// Set-up, step() and the particle stages (predict, pair forces, correct) of a Simulation.
#include "engine/sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "engine/core/errors.hpp"
#include "engine/core/math.hpp"
#include "engine/sim/step_runner.hpp"

namespace grainflow {
namespace {

void atomic_max(std::atomic<double>& a, double v) {
  double cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

template <int D>
StateArrays state_arrays(Particles<D>& p) {
  return {flat(p.x), flat(p.v), flat(p.d2), flat(p.d3), flat(p.d4), flat(p.d5),
          flat(p.q), flat(p.w), flat(p.q2), flat(p.q3), flat(p.q4), flat(p.q5)};
}

}  // namespace

template <int D>
SimulationT<D>::SimulationT(const Config& cfg, Particles<D> particles) : cfg_(cfg), p_(std::move(particles)) {
  const std::size_t n = p_.size();
  if (cfg_.simulation.integrator == IntegratorKind::verlet) {
    p_.drop_gear_derivatives();
  } else if (!p_.has_gear_derivatives()) {  // (the state of a Verlet run: zeros, as its checkpoint has)
    for (auto* a : {&p_.d3, &p_.d4, &p_.d5}) a->assign(n, V::Zero());
    for (auto* a : {&p_.q3, &p_.q4, &p_.q5}) a->assign(n, SpinTraits<D>::zero());
  }
  box_.width = cfg_.box.width;
  box_.height = cfg_.box.height;
  // A 3D simulation built without a box.depth (the library's tests) gets a cube's depth.
  if constexpr (D == 3) box_.depth = cfg_.box.depth > 0 ? cfg_.box.depth : cfg_.box.width;
  for (int w = 0; w < walls; ++w)
    box_.enabled[static_cast<std::size_t>(w)] = cfg_.box.walls[static_cast<std::size_t>(w)];
  grain_ = static_cast<std::size_t>(cfg_.parallel.grain);

  try {
    isa_ = choose_isa(cfg_.parallel.simd);
  } catch (const std::runtime_error& e) {
    throw InputError(cfg_.source + ": " + e.what());
  }
  state_kernels_ = &state_kernels<D>(isa_);
  law_ = make_contact_model<D>(cfg_.material, isa_);

  // Time step from the contact time of the lightest pair, asked of the law.
  double m_min = 1e300, r_min = 1e300, r_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    m_min = std::min(m_min, p_.mass[i]);
    r_min = std::min(r_min, p_.radius[i]);
    r_sum += p_.radius[i];
    if (p_.type[i] == ParticleType::intruder && intruder_ < 0) intruder_ = static_cast<std::int32_t>(i);
  }
  const double r_mean = n ? r_sum / static_cast<double>(n) : 1.0;
  d_.mean_diameter = 2.0 * r_mean;
  constexpr int pair = ContactModel<D>::grain_pair;
  const int nm = law_->materials();
  if (nm == 1) {
    d_.collision_time = law_->contact_time(pair, 0, 0, 0.5 * m_min, 0.5 * r_min);
    // The stiffest wall (all of them: a wall's parameters count even when it is off, as before).
    d_.collision_time_wall = law_->contact_time(0, 0, 0, m_min, r_min);
    for (int w = 1; w < walls; ++w)
      d_.collision_time_wall = std::min(d_.collision_time_wall, law_->contact_time(w, 0, 0, m_min, r_min));
  } else {
    // Several materials: each pair of materials present, at their lightest and smallest grains.
    std::vector<double> mm(static_cast<std::size_t>(nm), 1e300), rr(static_cast<std::size_t>(nm), 1e300);
    for (std::size_t i = 0; i < n; ++i) {
      mm[p_.material[i]] = std::min(mm[p_.material[i]], p_.mass[i]);
      rr[p_.material[i]] = std::min(rr[p_.material[i]], p_.radius[i]);
    }
    d_.collision_time = d_.collision_time_wall = 1e300;
    for (int a = 0; a < nm; ++a) {
      const auto ua = static_cast<std::size_t>(a);
      if (mm[ua] == 1e300) continue;  // no grain of this material
      for (int b = a; b < nm; ++b) {
        const auto ub = static_cast<std::size_t>(b);
        if (mm[ub] == 1e300) continue;
        d_.collision_time = std::min(
            d_.collision_time,
            law_->contact_time(pair, a, b, mm[ua] * mm[ub] / (mm[ua] + mm[ub]), rr[ua] * rr[ub] / (rr[ua] + rr[ub])));
      }
      for (int w = 0; w < walls; ++w)
        d_.collision_time_wall = std::min(d_.collision_time_wall, law_->contact_time(w, a, 0, mm[ua], rr[ua]));
    }
  }
  const double tc_min = std::min(d_.collision_time, d_.collision_time_wall);
  // The stiffest contact sets the step: the lightest pair, or the lightest grain on a stiffer wall.
  d_.dt = cfg_.simulation.dt > 0 ? cfg_.simulation.dt : cfg_.simulation.dt_fraction * tc_min;
  if (d_.dt > max_dt_fraction * tc_min && !cfg_.simulation.allow_large_dt) {
    std::ostringstream os;
    // Name the key the user set: dt itself, or the fraction of t_c that gave it.
    if (cfg_.simulation.dt > 0)
      os << cfg_.source << ": key 'simulation.dt' = " << d_.dt;
    else
      os << cfg_.source << ": key 'simulation.dt_fraction' = " << cfg_.simulation.dt_fraction << " (dt = " << d_.dt
         << ")";
    os << ": above the stability limit t_c/5 = " << max_dt_fraction * tc_min
       << " of the stiffest contact (set simulation.allow_large_dt = true to run anyway)";
    throw InputError(os.str());
  }
  d_.g = D == 2 ? std::hypot(cfg_.gravity[0], cfg_.gravity[1])
                : std::sqrt(cfg_.gravity[0] * cfg_.gravity[0] + cfg_.gravity[1] * cfg_.gravity[1] +
                            cfg_.gravity[2] * cfg_.gravity[2]);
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
  // Derived shaking values must be finite and resolvable by the step (named by the keys they
  // came from): Gamma = 1e308 or a period of 1e300 give an infinite amplitude, a period of
  // 1e-300 a sine no step can follow.
  if (d_.omega > 0 || d_.amplitude > 0) {
    const char* amp_key = sh.amplitude >= 0 ? "shaking.amplitude" : "shaking.gamma";
    const double amp_val = sh.amplitude >= 0 ? sh.amplitude : sh.gamma;
    const char* period_key = sh.period > 0 ? "shaking.period" : "shaking.period_steps";
    const double period_val = sh.period > 0 ? sh.period : static_cast<double>(sh.period_steps);
    std::ostringstream os;
    if (!(d_.period >= 2.0 * d_.dt)) {
      os << cfg_.source << ": key '" << period_key << "' = " << period_val << ": the period " << d_.period
         << " is shorter than two time steps (dt = " << d_.dt << ")";
      throw InputError(os.str());
    }
    if (!std::isfinite(d_.amplitude) || !std::isfinite(d_.amplitude * d_.omega * d_.omega) ||
        !std::isfinite(d_.gamma)) {
      os << cfg_.source << ": key '" << amp_key << "' = " << amp_val
         << ": gives a shaking amplitude A = " << d_.amplitude << " (with " << period_key << " = " << period_val
         << "), not a finite number";
      throw InputError(os.str());
    }
  }
  box_.shaking.amplitude = d_.amplitude;
  box_.shaking.omega = d_.omega;
  box_.shaking.start_time = sh.start_time + static_cast<double>(sh.start_steps) * d_.dt;
  box_.shaking.start_angle = 2.0 * pi * sh.start_phase;
  d_.skin = cfg_.neighbours.skin >= 0 ? cfg_.neighbours.skin : cfg_.neighbours.skin_fraction * r_mean;

  const std::size_t hs = law_->history_stride(), cs = law_->constant_stride();
  const std::size_t wall_hs = law_->wall_history_stride(), wall_cs = law_->wall_constant_stride();
  x_ref_ = p_.x;
  f_wall_.assign(n, V::Zero());
  tau_wall_.assign(n, SpinTraits<D>::zero());
  wall_power_.assign(n, 0.0);
  wall_active_.assign(n, 0);
  if (cfg_.simulation.energy_budget) wall_sliding_.assign(n, 0);
  wall_zeros_.assign(walls * std::max<std::size_t>(wall_hs, D), 0.0);
  // All pairs keeps no reference positions, so it has no displacement bound for the list: every
  // grain is a candidate, its rows in id order. Otherwise the rows are the candidates' (built
  // with the list, at the end of the set-up).
  wall_list_all_ = !cfg_.neighbours.wall_list || cfg_.simulation.detector == DetectorKind::all_pairs;
  wall_row_.assign(wall_list_all_ ? 0 : n, -1);
  const std::size_t rows = wall_list_all_ ? n : 0;
  wall_history_.assign(wall_hs * walls * rows, 0.0);
  wall_constants_.assign(wall_cs * walls * rows, 0.0);
  wall_force_.assign(static_cast<std::size_t>(D) * walls * rows, 0.0);  // the walls' forces are an output
  if (cfg_.simulation.energy_budget) {
    wall_bud_dn_.assign(walls * rows, 0.0);
    wall_bud_ds_.assign(walls * rows, 0.0);
    wall_bud_delta_.assign(walls * rows, 0.0);
    wall_bud_ft_.assign(walls * rows, V::Zero());
    if (law_->wall_rolls()) wall_bud_dr_.assign(walls * rows, 0.0);
  }
  for (std::size_t i = 0; i < rows; ++i)
    for (int w = 0; w < walls; ++w)
      law_->pair_constants(w, p_.material[i], p_.mass[i], p_.radius[i],
                           wall_constants_.data() + wall_cs * (walls * i + static_cast<std::size_t>(w)));
  list_ = std::make_unique<PairListT<D>>();
  next_ = std::make_unique<PairListT<D>>();
  springs_ = std::make_unique<PairListT<D>>();
  for (auto* l : {list_.get(), next_.get(), springs_.get()}) {
    l->history_stride = hs;
    l->constant_stride = cs;
    l->rolling_budget = cfg_.simulation.energy_budget && law_->rolls();
    l->double_buffered = cfg_.parallel.force_mode == ForceMode::pair_twice;
  }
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

  if (cfg_.observe.strobe_phase >= 0 && field_.nx > 0) {
    strobe_field_ = field_;  // the same grid, its own accumulators
    std::fill(strobe_field_.vx.begin(), strobe_field_.vx.end(), 0.0);
    std::fill(strobe_field_.vy.begin(), strobe_field_.vy.end(), 0.0);
    std::fill(strobe_field_.count.begin(), strobe_field_.count.end(), 0.0);
  }
  {
    double sum = 0.0;
    std::size_t grains = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (p_.type[i] == ParticleType::grain) {
        sum += 2.0 * p_.radius[i];
        ++grains;
      }
    small_diameter_ = grains ? sum / static_cast<double>(grains) : d_.mean_diameter;
    scratch_.reserve(grains);
  }
  budget_partial_.assign(5 * ((n + budget_chunk - 1) / budget_chunk), 0);

  exec_ = make_executor(cfg_.parallel.executor());
  disp_box_ = std::vector<DisplacementBox>(static_cast<std::size_t>(std::max(1, exec_->threads())));
  runner_ = make_step_runner([this](Stage s) { run_stage(s); }, *exec_);
  if (cfg_.simulation.detector == DetectorKind::cells) grid_ = std::make_unique<CellGrid<D>>(p_);
  exec_->execute([&] {
    if (cfg_.simulation.detector != DetectorKind::all_pairs) rebuild(d_.skin);
  });
  for (int w = 0; w < walls; ++w) walls_[static_cast<std::size_t>(w)] = box_.wall(w, 0.0);
  start_accelerations_ = cfg_.simulation.integrator == IntegratorKind::verlet;
  initial_contacts();
  update_wall_list();  // (the candidates' rows exist from the start: the observers of step 0 read them)
}

template <int D>
SimulationT<D>::~SimulationT() = default;

template <int D>
void SimulationT<D>::step(bool fuse_next) {
  if (start_accelerations_) initial_accelerations();
  fuse_ = fuse_next && cfg_.parallel.fuse;
  runner_->run_step();
  if (cfg_.simulation.energy_budget) accumulate_budget();
  if (list_->double_buffered) std::swap(list_->history_old, list_->history_new);
  ++st_.step;
  ++st_.steps_since_rebuild;
  st_.time = static_cast<double>(st_.step) * d_.dt;
}

template <int D>
void SimulationT<D>::run_stage(Stage s) {
  const auto t0 = std::chrono::steady_clock::now();
  switch (s) {
    case Stage::walls:
      stage_walls();
      break;
    case Stage::predict:
      stage_predict();
      break;
    case Stage::neighbours:
      stage_neighbours();
      break;
    case Stage::detect:
      stage_detect();
      break;
    case Stage::forces:
      stage_forces();
      if (moved_to_correct_ > 0) {  // (the tiles' correct ran inside the forces stage)
        stage_seconds_[static_cast<std::size_t>(Stage::correct)] += moved_to_correct_;
        stage_seconds_[static_cast<std::size_t>(Stage::forces)] -= moved_to_correct_;
        moved_to_correct_ = 0.0;
      }
      break;
    case Stage::correct:
      stage_correct();
      break;
    default:
      break;
  }
  stage_seconds_[static_cast<std::size_t>(s)] +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The predictor, and the neighbour check's largest displacement since the last rebuild, taken
// while the positions are in cache (stage_neighbours reads it). After a fused step (step(true))
// the corrector's pass has done both.
template <int D>
void SimulationT<D>::stage_predict() {
  if (ahead_) {
    ahead_ = false;
    return;
  }
  const PredictArgs a = predict_args();
  reset_displacement_box();
  exec_->for_blocks(p_.size(), grain_, site_predict, [&](std::size_t b, std::size_t e) { predict_block(a, b, e); });
}

template <int D>
PredictArgs SimulationT<D>::predict_args() {
  PredictArgs a{};
  a.s = state_arrays(p_);
  a.x_ref = cfg_.simulation.detector != DetectorKind::all_pairs ? flat(x_ref_) : nullptr;
  a.dt = d_.dt;
  a.gear = cfg_.simulation.integrator == IntegratorKind::gear;
  return a;
}

template <int D>
void SimulationT<D>::reset_displacement_box() {
  constexpr double none = -std::numeric_limits<double>::infinity();
  for (DisplacementBox& t : disp_box_) {
    for (auto& d : t.v) d.store(none, std::memory_order_relaxed);
    t.bad.store(false, std::memory_order_relaxed);
  }
}

// Predicts [b, e) and folds the block's displacement box into disp_box_ (maxima: the same
// result in any block order).
template <int D>
void SimulationT<D>::predict_block(const PredictArgs& a, std::size_t b, std::size_t e) {
  const double inf = std::numeric_limits<double>::infinity();
  double box[displacement_box_size<D>];
  for (int c = 0; c < D; ++c) {
    box[2 * c] = inf;
    box[2 * c + 1] = -inf;
  }
  box[2 * D] = 0.0;
  state_kernels_->predict(a, b, e, box);
  if (!a.x_ref) return;
  bool finite = true;
  for (int c = 0; c < 2 * D; ++c) finite = finite && std::isfinite(box[c]);
  // (An index outside the backend's threads, which no backend gives, would share box 0: still
  // correct, the folds are atomic.)
  const auto t = static_cast<std::size_t>(exec_->thread_index());
  DisplacementBox& mine = disp_box_[t < disp_box_.size() ? t : 0];
  if (!finite) mine.bad.store(true, std::memory_order_relaxed);
  for (int c = 0; c < D; ++c) {
    atomic_max(mine.v[static_cast<std::size_t>(2 * c)], -box[2 * c]);
    atomic_max(mine.v[static_cast<std::size_t>(2 * c + 1)], box[2 * c + 1]);
  }
  atomic_max(mine.v[2 * D], box[2 * D]);
}

template <int D>
void SimulationT<D>::require_current(const char* who) const {
  // (A step that went non-finite is reported from its predicted state: see stage_correct.)
  if (ahead_ && !(guard_flag_.load(std::memory_order_relaxed) & guard_nan))
    throw std::logic_error(std::string(who) +
                           " read the state after a fused step (Simulation::step(true) before an observed step)");
}

// The frames' contacts and a domain's gathered view read each slot's fn and ft2; nothing else.
template <int D>
bool SimulationT<D>::keeps_contact_forces() const {
  return cfg_.output.vtk || hooks_ != nullptr || keep_contact_forces_;
}

template <int D>
void SimulationT<D>::keep_contact_forces() {
  keep_contact_forces_ = true;
  list_->fn.resize(list_->slots());
  list_->ft2.resize(list_->slots());
}

// The slots mode without direct sums: correct gathers U from the slots' forces and torques.
template <int D>
bool SimulationT<D>::gathers() const {
  return cfg_.parallel.force_mode == ForceMode::slots && !direct_sums();
}

template <int D>
bool SimulationT<D>::keeps_slot_forces() const {
  return gathers() || cfg_.output.vtk;
}

// No domain reads the slots' results: the slots mode sums U in the force loop
// (SlotForceArgs::u_f), with the gather's bits, and keeps no transpose. One thread: one block
// over every row; several: one tile per thread (stage_forces). With frames (output.vtk) the
// slot forces are kept, and written on the unfused steps only: a frame follows one of those.
template <int D>
bool SimulationT<D>::direct_sums() const {
  return cfg_.parallel.force_mode == ForceMode::slots && exec_ && hooks_ == nullptr;
}

template <int D>
SlotOutputs<D> SimulationT<D>::slot_outputs(PairListT<D>& l) {
  SlotOutputs<D> o{l.double_buffered ? l.history_new.data() : l.history_old.data(), l.fn.data(), l.ft2.data(),
                   l.sliding.data()};
  if (!keeps_contact_forces()) o.fn = o.ft2 = nullptr;
  // A fused step is read by no output (only the energy budget reads the contacts' sliding flags
  // in the step): its contact state is not written. The next read follows an unfused step,
  // which writes it (require_current refuses any state reader after a fused step).
  if (fuse_ && !cfg_.simulation.energy_budget) {
    o.fn = o.ft2 = nullptr;
    o.sliding = nullptr;
  }
  // The slots kernel writes each slot's force itself; in pair-twice mode the lower id books it
  // for the outputs.
  if (cfg_.parallel.force_mode == ForceMode::pair_twice && keeps_slot_forces()) o.force = flat(l.force);
  if (cfg_.simulation.energy_budget) {
    o.bud_dn = l.bud_dn.data();
    o.bud_ds = l.bud_ds.data();
    o.bud_ft = flat(l.bud_ft);
    o.bud_n = flat(l.bud_n);
    o.bud_delta = l.bud_delta.data();
    if (l.rolling_budget) o.bud_dr = l.bud_dr.data();
  }
  return o;
}

// A particle's contact force is U + L: U sums the pairs in which it is the higher id, L those in
// which it is the lower id, each in ascending partner id. Both force modes form exactly these
// sums, so they agree bit for bit whatever the backend and thread count.
//
// Slots (default): each contact evaluated once; the lower id sums it at once (L, into p.f),
// the higher id gathers it from the slot in stage_correct (U). An open slot holds +0 force and
// -0 torque, which leave the gather's sums bit-for-bit unchanged, so the gather needs no
// branch. The contact test is fused in. Pair-twice (the paper's): each particle evaluates all
// of its contacts, the contact test is the detect stage's.
template <int D>
void SimulationT<D>::stage_forces() {
  auto& l = *list_;
  if (cfg_.parallel.force_mode == ForceMode::pair_twice) {
    PairTwiceArgs<D> a{};
    a.x = flat(p_.x);
    a.v = flat(p_.v);
    a.w = flat(p_.w);
    a.r = p_.radius.data();
    a.adj_row = l.adj_row.data();
    a.adj_partner = l.adj_partner.data();
    a.adj_slot = l.adj_slot.data();
    a.active = l.active.data();
    a.constants = l.constants.data();
    a.h_old = l.history_old.data();
    a.pf = flat(p_.f);
    a.pt = flat(p_.tau);
    a.out = slot_outputs(l);
    a.dt = d_.dt;
    a.material = p_.material.data();
    a.materials = law_->materials();
    const ContactModel<D>& law = *law_;
    const WallForceArgs<D> wa = wall_force_args();
    exec_->for_blocks(p_.size(), grain_, site_forces, [&](std::size_t b, std::size_t e) {
      law.pair_twice(a, b, e);
      wall_forces_of(wa, b, e);
    });
    return;
  }
  SlotForceArgs<D> a{};
  a.x = flat(p_.x);
  a.v = flat(p_.v);
  a.w = flat(p_.w);
  a.r = p_.radius.data();
  a.row = l.row.data();
  a.partner = l.partner.data();
  a.constants = l.constants.data();
  a.h_old = l.history_old.data();
  a.force = flat(l.force);
  a.tau_hi = flat(l.tau_hi);
  a.active = l.active.data();
  a.pf = flat(p_.f);
  a.pt = flat(p_.tau);
  a.out = slot_outputs(l);
  a.dt = d_.dt;
  a.max_overlap = cfg_.simulation.max_overlap;
  a.material = p_.material.data();
  a.materials = law_->materials();
  const ContactModel<D>& law = *law_;
  const WallForceArgs<D> wa = wall_force_args();
  if (direct_sums()) {
    const std::size_t n = p_.size();
    if (u_f_.size() != n) {  // once per run (the grain count is fixed)
      u_f_.resize(n);
      u_t_.resize(n);
    }
    a.u_f = flat(u_f_);
    a.u_t = flat(u_t_);
    a.force = keeps_slot_forces() && !fuse_ ? flat(l.force) : nullptr;  // (for a frame)
    a.tau_hi = nullptr;
    if (tile_count() == 1) {
      std::fill(u_f_.begin(), u_f_.end(), V::Zero());
      std::fill(u_t_.begin(), u_t_.end(), SpinTraits<D>::zero());
      if (law.slot_forces(a, 0, n)) guard_flag_.fetch_or(guard_overlap, std::memory_order_relaxed);
      wall_forces_of(wa, 0, n);
      return;
    }
    a.cross_f = tiles_.f.data();
    a.cross_tlo = tiles_.tlo.data();
    a.cross_thi = tiles_.thi.data();
    a.cross_slot = tiles_.slot.data();
    a.cross_row = tiles_.from_row.data();
    ++tiles_.epoch;
    // A fused step: each tile corrects and predicts its own grains as
    // soon as its forces are in (tile_rest), in the same parallel loop: one fork and join per
    // step instead of two, and no thread waits at the end of the forces for a tile with more
    // pairs while its own grains' correct could run. Nothing else in the step reads a tile's
    // grains once its forces are done (the crossings into and out of it are evaluated before
    // its rows), and a grain's correct and predict are the same kernels on the same data: the
    // same bits.
    const bool rest = fuse_ && guard_flag_.load(std::memory_order_relaxed) == 0;
    CorrectArgs<D> ca{};
    PredictArgs pa{};
    if (rest) {
      ca = correct_args(d_.dt);
      pa = fused_predict_args();
      tiles_.started.store(0, std::memory_order_relaxed);
      tiles_.forced.store(0, std::memory_order_relaxed);
      tiles_.pending.assign(tile_count(), 0);
      tiles_.rest_seconds.assign(tile_count(), 0.0);
    }
    exec_->for_blocks(tile_count(), 1, site_tiles, [&](std::size_t b, std::size_t e) {
      for (std::size_t t = b; t < e; ++t) {
        if (rest) tiles_.started.fetch_add(1, std::memory_order_relaxed);
        if (tile_forces(a, wa, t)) guard_flag_.fetch_or(guard_overlap, std::memory_order_relaxed);
        if (!rest) continue;
        tiles_.forced.fetch_add(1, std::memory_order_release);  // (after its guard bits)
        tile_rest(ca, pa, t);
      }
    });
    if (rest) {
      // The step's force guards are all in: predict the tiles that could not wait, unless one
      // tripped (then the run stops with this step's corrected state, as stage_correct does).
      const bool predict = (guard_flag_.load(std::memory_order_acquire) & ~guard_nan) == 0;
      if (predict)
        for (std::size_t t = 0; t < tile_count(); ++t)
          if (tiles_.pending[t]) predict_fused(pa, tiles_.row[t], tiles_.row[t + 1]);
      ahead_ = predict;
      fused_steps_ += predict ? 1 : 0;
      corrected_in_tiles_ = true;
      moved_to_correct_ = *std::max_element(tiles_.rest_seconds.begin(), tiles_.rest_seconds.end());
    }
    return;
  }
  exec_->for_blocks(p_.size(), grain_, site_forces, [&](std::size_t b, std::size_t e) {
    if (law.slot_forces(a, b, e)) guard_flag_.fetch_or(guard_overlap, std::memory_order_relaxed);
    wall_forces_of(wa, b, e);
  });
}

namespace {
// A short wait for another thread's part (it is running: a claimed part is being computed).
inline void spin_pause(int& spins) {
  cpu_pause();
  if (++spins > 4096) std::this_thread::yield();  // (over-subscribed: the claimer may be descheduled)
}
}  // namespace

// Tile t of a tiled step (several threads; direct_sums): the grains [b, e) of its rows get
// exactly the serial sums. U of a grain adds its pairs in ascending lower id from +0: first the
// crossings into the tile (lower ids in earlier tiles, below every row of the tile), then the
// tile's own rows in order, as the single block does. So the tile needs every crossing of the
// tiles up to itself evaluated first (the crossings out of its own rows too, whose L it adds in
// slot order): it claims the free parts among those, starting at its share so that the tiles
// rarely meet, computes them, and waits for the parts others claimed. Each part is computed
// once per step, whoever does it, with the same bits; a wait is only ever on a part being
// computed, so it cannot deadlock, whatever the backend runs concurrently.
template <int D>
bool SimulationT<D>::tile_forces(const SlotForceArgs<D>& a, const WallForceArgs<D>& wa, std::size_t t) {
  Tiles& tl = tiles_;
  const ContactModel<D>& law = *law_;
  bool bad = false;
  const std::size_t all = tl.slot.size(), need = tl.cross[t + 1], parts = (need + tl.part - 1) / tl.part;
  const std::uint64_t claimed = 2 * tl.epoch, done = claimed + 1;
  const std::size_t first = parts * t / tile_count();
  for (std::size_t q = 0; q < parts; ++q) {
    const std::size_t p = (first + q) % parts;
    std::uint64_t v = tl.state[p].load(std::memory_order_relaxed);
    if (v < claimed && tl.state[p].compare_exchange_strong(v, claimed, std::memory_order_relaxed)) {
      bad |= law.cross_forces(a, p * tl.part, std::min(all, (p + 1) * tl.part));
      tl.state[p].store(done, std::memory_order_release);
    }
  }
  for (std::size_t p = 0; p < parts; ++p) {
    int spins = 0;
    while (tl.state[p].load(std::memory_order_acquire) != done) spin_pause(spins);
  }
  const std::size_t b = tl.row[t], e = tl.row[t + 1];
  const auto start = std::chrono::steady_clock::now();
  tl.best[t] = std::min(tl.best[t], tl.step[t]);  // (the previous step's; +inf for the first of a build)
  std::fill(u_f_.begin() + static_cast<long>(b), u_f_.begin() + static_cast<long>(e), V::Zero());
  std::fill(u_t_.begin() + static_cast<long>(b), u_t_.begin() + static_cast<long>(e), SpinTraits<D>::zero());
  constexpr int R = rot_dofs<D>;
  for (std::size_t s = tl.in[t]; s < tl.in[t + 1]; ++s) {
    const std::size_t j = tl.into[s] >> 32, c = tl.into[s] & 0xffffffffu;
    for (int k = 0; k < D; ++k) a.u_f[D * j + k] += -tl.f[D * c + k];
    for (int k = 0; k < R; ++k) a.u_t[R * j + k] += tl.thi[R * c + k];
  }
  SlotForceArgs<D> at = a;
  at.cross_at = tl.cross[t];
  bad |= law.slot_forces(at, b, e);
  wall_forces_of(wa, b, e);
  tl.step[t] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return bad;
}

// The rest of tile t's fused step (stage_forces): correct its grains (and turn their
// orientations), then predict them for the next step once every tile's forces are in: a force
// guard tripped anywhere stops the run with this step's corrected state, so no grain may be
// predicted before the last tile's guards are known. A tile waits for that only while every
// tile is running (started: then the wait ends); otherwise (a thread ran several tiles, or the
// backend has fewer threads than tiles) its predict is left to stage_forces (pending), so no
// tile waits for one that has not begun.
template <int D>
void SimulationT<D>::tile_rest(const CorrectArgs<D>& ca, const PredictArgs& pa, std::size_t t) {
  Tiles& tl = tiles_;
  const std::size_t b = tl.row[t], e = tl.row[t + 1], tiles = tile_count();
  auto start = std::chrono::steady_clock::now();
  correct_range(ca, b, e);
  double spent = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  bool all_in = tl.forced.load(std::memory_order_acquire) == tiles;
  if (!all_in && tl.started.load(std::memory_order_relaxed) == tiles) {
    int spins = 0;
    while (tl.forced.load(std::memory_order_acquire) != tiles) spin_pause(spins);
    all_in = true;
  }
  if (!all_in) {
    tl.pending[t] = 1;
  } else if ((guard_flag_.load(std::memory_order_relaxed) & ~guard_nan) == 0) {
    start = std::chrono::steady_clock::now();
    predict_fused(pa, b, e);
    spent += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  tl.step[t] += spent;  // (the balance: this tile's own work, not its wait)
  tl.rest_seconds[t] = spent;
}

// The corrector on [b, e), and the 3D orientations turned by the corrected spins.
template <int D>
void SimulationT<D>::correct_range(const CorrectArgs<D>& a, std::size_t b, std::size_t e) {
  if (state_kernels_->correct(a, b, e)) guard_flag_.fetch_or(guard_nan, std::memory_order_relaxed);
  if constexpr (D == 3)
    state_kernels_->orient(reinterpret_cast<double*>(p_.orientation.data()), flat(p_.w), b, e, d_.dt);
}

// A fused step's predict (the next step's, in the corrector's pass): the arguments, with the
// displacement boxes reset (and, with the energy budget, room for the corrected velocities) ...
template <int D>
PredictArgs SimulationT<D>::fused_predict_args() {
  if (cfg_.simulation.energy_budget && v_seen_.size() != p_.size()) {  // once per run (the grain count is fixed)
    v_seen_.resize(p_.size());
    w_seen_.resize(p_.size());
  }
  reset_displacement_box();
  return predict_args();
}

// ... and the predict of [b, e), the corrected velocities and spins kept first with the energy
// budget (accumulate_budget reads them).
template <int D>
void SimulationT<D>::predict_fused(const PredictArgs& pa, std::size_t b, std::size_t e) {
  if (cfg_.simulation.energy_budget) {
    const auto lb = static_cast<long>(b), le = static_cast<long>(e);
    std::copy(p_.v.begin() + lb, p_.v.begin() + le, v_seen_.begin() + lb);
    std::copy(p_.w.begin() + lb, p_.w.begin() + le, w_seen_.begin() + lb);
  }
  predict_block(pa, b, e);
}

// A pass over every grain: with tiles, one block per tile (the grains whose forces that tile's
// thread summed, so that with a static schedule their data stays in one core's cache); else
// the executor's blocks.
template <int D>
void SimulationT<D>::for_grains(LoopSite site, FunctionRef<void(std::size_t, std::size_t)> body) {
  if (tile_count() == 1) return exec_->for_blocks(p_.size(), grain_, site, body);
  exec_->for_blocks(tile_count(), 1, site_tiles, [&](std::size_t b, std::size_t e) {
    for (std::size_t t = b; t < e; ++t) {
      const auto start = std::chrono::steady_clock::now();
      body(tiles_.row[t], tiles_.row[t + 1]);
      tiles_.step[t] += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
  });
}

// One pass per particle: gather U (slots mode), add walls and gravity, correct, check.
template <int D>
CorrectArgs<D> SimulationT<D>::correct_args(double dt) {
  CorrectArgs<D> a{};
  const bool direct = direct_sums();
  const bool gather = gathers();
  if (direct) {
    a.u_f = flat(u_f_);
    a.u_t = flat(u_t_);
  }
  a.in_row = list_->in_row.data();
  a.in_slot = list_->in_slot.data();
  a.slot_f = gather ? flat(list_->force) : nullptr;
  a.slot_t = gather ? flat(list_->tau_hi) : nullptr;
  a.f_wall = flat(f_wall_);
  a.tau_wall = flat(tau_wall_);
  a.mass = p_.mass.data();
  a.inv_mass = p_.inv_mass.data();
  a.inv_inertia = p_.inv_inertia.data();
  a.pf = flat(p_.f);
  a.pt = flat(p_.tau);
  a.s = state_arrays(p_);
  for (int c = 0; c < D; ++c) a.g[c] = cfg_.gravity[static_cast<std::size_t>(c)];
  a.dt = dt;
  a.gear = cfg_.simulation.integrator == IntegratorKind::gear;
  return a;
}

template <int D>
void SimulationT<D>::correct_blocks(double dt) {
  const CorrectArgs<D> a = correct_args(dt);
  const auto kernel = state_kernels_->correct;
  for_grains(site_correct, [&](std::size_t b, std::size_t e) {
    if (kernel(a, b, e)) guard_flag_.fetch_or(guard_nan, std::memory_order_relaxed);
  });
}

template <int D>
void SimulationT<D>::stage_correct() {
  if (corrected_in_tiles_) {  // stage_forces did it (tile_rest)
    corrected_in_tiles_ = false;
    return;
  }
  const CorrectArgs<D> a = correct_args(d_.dt);
  // step(true): the next step's predict on the same block, unless a force stage of this step
  // tripped a guard (then the run stops here, with this step's corrected state for failed/). A
  // non-finite corrected state (guard_nan, found in this pass) still gets predicted: its
  // failed/ state is then the prediction of the step after, non-finite as well, and the
  // failure message says so (RunSession::finish).
  const bool fuse = fuse_ && guard_flag_.load(std::memory_order_relaxed) == 0;
  const PredictArgs pa = fuse ? fused_predict_args() : PredictArgs{};
  for_grains(site_correct, [&](std::size_t b, std::size_t e) {
    correct_range(a, b, e);
    if (fuse) predict_fused(pa, b, e);
  });
  if (fuse) {
    ahead_ = true;
    ++fused_steps_;
  }
}

// Velocity Verlet's start (LAMMPS computes the same forces in its setup): the forces of the
// start state, x(0) and v(0), with the walls at t = 0, give a(0) and alpha(0), which the first
// half kick uses. Before this, the stored accelerations of a fresh run were zero, so the first
// half kick left out the start forces: a falling grain's velocity lagged by g dt / 2 for the
// whole flight, and every grain's position by the first step's a(0) dt^2 / 2. The evaluation
// moves no grain and loads no spring: the springs it loads (the wall springs, and the pair springs
// of the slots mode, both updated in place) are put back, and in pair-twice mode it writes
// history_new, which step() does not swap after it; the energy budget books nothing (it books in
// step()). The corrector's pass with dt = 0 sets a = F/m (with the step's own sums, bit for bit)
// and adds a * 0 to v.
template <int D>
void SimulationT<D>::initial_accelerations() {
  start_accelerations_ = false;
  // A fresh run's springs are all +0 (no copy: 10^6 spheres in 3D would hold ~340 MB of copies,
  // pair and wall springs); any other start keeps a copy (once per run).
  const auto zero = [](const std::vector<double>& h) { return all_plus_zero(h.data(), h.size()); };
  const bool pairs_in_place = !list_->double_buffered;
  const bool pairs_zero = !pairs_in_place || zero(list_->history_old);
  const bool walls_zero = zero(wall_history_);
  std::vector<double> pair_springs, wall_springs;
  if (!pairs_zero) pair_springs = list_->history_old;
  if (!walls_zero) wall_springs = wall_history();  // (every grain's: the evaluation may rebuild the list)
  exec_->execute([&] {
    for (int w = 0; w < walls; ++w) walls_[static_cast<std::size_t>(w)] = box_.wall(w, st_.time);
    update_wall_list();
    stage_detect();
    stage_forces();
    correct_blocks(0.0);
  });
  if (pairs_in_place) {
    if (pairs_zero)
      std::fill(list_->history_old.begin(), list_->history_old.end(), 0.0);
    else
      list_->history_old = std::move(pair_springs);
  }
  if (walls_zero)
    std::fill(wall_history_.begin(), wall_history_.end(), 0.0);
  else
    set_wall_state(wall_springs);
}

template <int D>
void SimulationT<D>::restore(std::vector<std::uint32_t> row, std::vector<std::uint32_t> partner,
                             std::vector<double> history, std::vector<double> wall_history, std::vector<V> x_ref,
                             const DynamicState& st) {
  auto& l = *list_;
  l.row = std::move(row);
  l.partner = std::move(partner);
  l.size_slots(cfg_.simulation.energy_budget, keeps_slot_forces(), gathers(), keeps_contact_forces());
  l.history_old = std::move(history);
  set_wall_state(wall_history);
  x_ref_ = std::move(x_ref);
  st_ = st;
  after_restore();
  start_accelerations_ = false;  // the checkpoint carries them
}

template <int D>
void SimulationT<D>::after_restore() {
  ahead_ = false;
  set_pair_constants(*list_);
  build_adjacency(*list_, *exec_, grain_, cfg_.parallel.force_mode == ForceMode::pair_twice, !direct_sums());
  build_tiles();
  wall_list_stale_ = true;
  if (list_->double_buffered) list_->history_new.resize(list_->history_old.size());
  st_.time = static_cast<double>(st_.step) * d_.dt;
  for (int w = 0; w < walls; ++w) walls_[static_cast<std::size_t>(w)] = box_.wall(w, st_.time);
}

template <int D>
std::string SimulationT<D>::describe() const {
  std::ostringstream os;
  os.precision(6);
  os << "grainflow: " << p_.size() << (D == 3 ? " spheres (3D: density per volume, m = rho 4/3 pi r^3)" : " particles")
     << ", dt=" << d_.dt << ", t_c=" << d_.collision_time << " (dt = t_c/" << d_.collision_time / d_.dt
     << "), A=" << d_.amplitude << ", omega=" << d_.omega << ", Gamma=" << d_.gamma << ", g=" << d_.g
     << ", A/d=" << d_.amplitude / d_.mean_diameter << ", period=" << d_.period << " ("
     << (d_.dt > 0 ? d_.period / d_.dt : 0) << " steps), skin=" << d_.skin
     << ", detector=" << to_string(cfg_.simulation.detector) << ", integrator=" << to_string(cfg_.simulation.integrator)
     << ", backend=" << to_string(cfg_.parallel.backend) << " x" << cfg_.parallel.threads
     << ", simd=" << isa_name(isa_);
  if (cfg_.material.law != LawKind::linear) os << ", law=" << law_->name();  // (the paper's keeps its line)
  if (cfg_.material.law == LawKind::hertz)
    os << " (t_c = Hertz contact time at impact_speed = " << cfg_.material.grain.impact_speed << ")";
  const MaterialConfig& mc = cfg_.material;
  for (int w = 0; w < walls; ++w)  // a wall with a law of its own
    if (box_.enabled[static_cast<std::size_t>(w)] && mc.wall_law(w) != mc.law)
      os << ", " << wall_section_names[static_cast<std::size_t>(w)] << " wall law=" << law_->wall_law_name(w);
  if (mc.count() > 1) {  // each material with its grain count, and the rule for pairs without a table
    const std::vector<std::size_t> count = mc.grain_counts(p_.material);
    os << ", materials=";
    for (int m = 0; m < mc.count(); ++m)
      os << (m ? "," : "") << mc.name_of(m) << "(" << count[static_cast<std::size_t>(m)] << ")";
    os << " (pairs: " << mc.pairs.size() << " tables, else "
       << (mc.mixing == MixingRule::harmonic ? "harmonic mean" : "none") << ")";
  }
  // LAMMPS's conventions, when asked for (the defaults keep the line as it was).
  bool per_mass = mc.grain.damping_per_mass > 0.0 || mc.wall.damping_per_mass > 0.0;
  for (const auto& w : mc.walls) per_mass |= w && w->damping_per_mass > 0.0;
  for (const auto& m : mc.extra) per_mass |= m.params.damping_per_mass > 0.0;
  if (mc.lever_arm != LeverArm::contact_point)
    os << ", lever_arm=" << lever_arm_names[static_cast<std::size_t>(mc.lever_arm)];
  if (cfg_.shaking.wall_velocity != WallVelocityTime::grains)
    os << ", wall_velocity=" << wall_velocity_names[static_cast<std::size_t>(cfg_.shaking.wall_velocity)];
  if (per_mass) os << ", normal damping per unit mass (damping_per_mass)";
  return os.str();
}

template class SimulationT<2>;
template class SimulationT<3>;

}  // namespace grainflow
