// The stroboscopic observer of the shaken bed (strobe.csv, strobe_field.csv) and the settled
// bed's packing fraction and coordination (summary.json "settled_bed"). Both read the state
// only; neither changes a bit of the run.
#include <algorithm>
#include <cmath>

#include "engine/sim/simulation.hpp"

namespace grainflow {
namespace {

// Area (2D) or volume (3D) of a disk / sphere of radius r whose centre is h above a line
// (plane), lying below it: r^2 acos(-h/r) + h sqrt(r^2 - h^2) in 2D, the cap pi c^2 (3r - c)/3
// with c = r + h in 3D (clamped at |h| >= r).
template <int D>
double measure_below(double h, double r) {
  if (h <= -r) return 0.0;
  if constexpr (D == 2) {
    if (h >= r) return pi * r * r;
    return r * r * std::acos(-h / r) + h * std::sqrt(r * r - h * h);
  } else {
    if (h >= r) return 4.0 / 3.0 * pi * r * r * r;
    const double c = r + h;
    return pi * c * c * (3.0 * r - c) / 3.0;
  }
}

}  // namespace

// Mean height of the small grains above the floor.
template <int D>
double SimulationT<D>::bed_cm_height() const {
  const double floor = box_.floor_y(st_.time);
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < p_.size(); ++i)
    if (p_.type[i] == ParticleType::grain) {
      sum += p_.x[i][1] - floor;
      ++count;
    }
  return count ? sum / static_cast<double>(count) : 0.0;
}

template <int D>
double SimulationT<D>::surface_h95() const {
  const double floor = box_.floor_y(st_.time);
  scratch_.clear();
  for (std::size_t i = 0; i < p_.size(); ++i)
    if (p_.type[i] == ParticleType::grain) scratch_.push_back(p_.x[i][1] - floor);
  if (scratch_.empty()) return 0.0;
  // The smallest height with at least 95 % of the grains at or below it.
  const auto k = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(scratch_.size()))) - 1;
  std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<long>(k), scratch_.end());
  return scratch_[k];
}

template <int D>
bool SimulationT<D>::bed_due(double time) const {
  if (strobe_.bed.valid || time < box_.shaking.start_time) return false;
  // Runs with a settle stage, or with the strobe on.
  return box_.shaking.start_time > 0.0 || cfg_.observe.strobe_phase >= 0;
}

// Whether sample_strobe at this time takes a row (before the first call: assumed so).
template <int D>
bool SimulationT<D>::strobe_due(double time) const {
  const double target = cfg_.observe.strobe_phase;
  if (target < 0 || d_.omega == 0.0 || time < box_.shaking.start_time) return false;
  if (!strobe_.started) return true;
  return box_.shaking.cycles(time) >= target + static_cast<double>(strobe_.next) - 1e-9;
}

template <int D>
bool SimulationT<D>::measure_bed_if_due() {
  if (!bed_due(st_.time)) return false;
  require_current("the settled-bed measure");
  BedStats& b = strobe_.bed;
  const double floor = box_.floor_y(st_.time);
  const double d = small_diameter_;
  const double h95 = surface_h95();
  // A band clear of the floor's and the surface's layers; the whole bed if it is too thin.
  double lo = 2.0 * d, hi = h95 - 2.0 * d;
  if (!(hi > lo)) {
    lo = 0.0;
    hi = std::max(h95, d);
  }
  double inside = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) {
    const double y = p_.x[i][1] - floor, r = p_.radius[i];
    inside += measure_below<D>(hi - y, r) - measure_below<D>(lo - y, r);
  }
  double band = box_.width * (hi - lo);
  if constexpr (D == 3) band *= box_.depth;
  const Observables o = observe();
  b.valid = true;
  b.step = st_.step;
  b.time = st_.time;
  b.packing_fraction = inside / band;
  b.contacts = o.contacts;
  b.coordination = p_.size() ? 2.0 * static_cast<double>(o.contacts) / static_cast<double>(p_.size()) : 0.0;
  b.surface_height = h95 / d;
  b.kinetic_energy = o.kinetic;
  b.cm_height = bed_cm_height();
  return true;
}

template <int D>
bool SimulationT<D>::sample_strobe(StrobeRow& row) {
  const double target = cfg_.observe.strobe_phase;
  if (target < 0 || d_.omega == 0.0 || st_.time < box_.shaking.start_time) return false;
  const double u = box_.shaking.cycles(st_.time);
  if (!strobe_.started) {
    // The first strobe is the first phase target + n at or after the start phase.
    strobe_.first = static_cast<long>(std::ceil(cfg_.shaking.start_phase - target - 1e-9));
    // A run resumed from a checkpoint without strobe state goes on from the next strobe.
    strobe_.next = std::max(strobe_.first, static_cast<long>(std::ceil(u - target - 1e-9)));
    strobe_.started = 1;
  }
  if (u < target + static_cast<double>(strobe_.next) - 1e-9) return false;
  require_current("the strobe");
  const double floor = box_.floor_y(st_.time);
  const double d = small_diameter_;
  row.step = st_.step;
  row.cycle = strobe_.next - strobe_.first;
  row.time = st_.time;
  row.phase = box_.shaking.phase(st_.time);
  row.floor_y = floor;
  const double h95 = surface_h95();
  row.surface_height = h95 / d;
  row.intruder_height = intruder_ >= 0 ? (p_.x[static_cast<std::size_t>(intruder_)][1] - floor) / d : 0.0;
  row.intruder_depth = intruder_ >= 0 ? row.surface_height - row.intruder_height : 0.0;
  double ke = 0.0;  // in the frame of the box
  const double vbox = box_.shaking.velocity(st_.time);
  for (std::size_t i = 0; i < p_.size(); ++i) {
    double rot;
    if constexpr (D == 2)
      rot = 0.5 * p_.inertia[i] * p_.w[i] * p_.w[i];
    else
      rot = 0.5 * p_.inertia[i] * p_.w[i].squaredNorm();
    V v = p_.v[i];
    v[1] -= vbox;
    ke += 0.5 * p_.mass[i] * v.squaredNorm() + rot;
  }
  row.kinetic_energy = ke;
  row.contacts = count_contacts();
  // Displacements since the last strobe, per period, binned where they started, in the frame
  // of the bed's centre of mass (placed at the settled bed's): a bed still in flight at the
  // strobe is lifted as a whole, which would otherwise put its grains into the bins above the
  // landed bed and count the lift and the fall back as transport (docs/bne/README.md).
  const double cm = bed_cm_height();
  if (std::isnan(strobe_.bed.cm_height)) strobe_.bed.cm_height = cm;
  const double lift = cm - strobe_.bed.cm_height;
  Field& f = strobe_field_;
  const std::size_t n = p_.size();
  const bool have_prev = strobe_prev_.size() == n;
  if (!have_prev) strobe_prev_.assign(n, V::Zero());
  for (std::size_t i = 0; i < n; ++i) {
    V now = p_.x[i];
    now[1] -= floor + lift;
    if (have_prev && f.nx > 0 && p_.type[i] == ParticleType::grain) {
      const V& from = strobe_prev_[i];
      const int cx = static_cast<int>(std::floor(from[0] / f.dx));
      const int cy = static_cast<int>(std::floor(from[1] / f.dy));
      if (cx >= 0 && cy >= 0 && cx < f.nx && cy < f.ny) {
        const std::size_t c =
            static_cast<std::size_t>(cy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(cx);
        f.vx[c] += (now[0] - from[0]) / d_.period;
        f.vy[c] += (now[1] - from[1]) / d_.period;
        f.count[c] += 1.0;
      }
    }
    strobe_prev_[i] = now;
  }
  strobe_.next = std::max(strobe_.next + 1, static_cast<long>(std::floor(u - target + 1e-9)) + 1);
  return true;
}

template double SimulationT<2>::bed_cm_height() const;
template double SimulationT<3>::bed_cm_height() const;
template double SimulationT<2>::surface_h95() const;
template double SimulationT<3>::surface_h95() const;
template bool SimulationT<2>::bed_due(double) const;
template bool SimulationT<3>::bed_due(double) const;
template bool SimulationT<2>::strobe_due(double) const;
template bool SimulationT<3>::strobe_due(double) const;
template bool SimulationT<2>::measure_bed_if_due();
template bool SimulationT<3>::measure_bed_if_due();
template bool SimulationT<2>::sample_strobe(StrobeRow&);
template bool SimulationT<3>::sample_strobe(StrobeRow&);

}  // namespace grainflow
