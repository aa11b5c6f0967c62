// Gravitational deposition of disks (the "poured" layout); see deposit.hpp.
#include "engine/io/deposit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace grainflow {
namespace {

constexpr double half_pi = 1.57079632679489661923;
constexpr int max_moves = 4096;  // falls and rolls of one disk (a few are usual)

// Whether two frictionless contacts with normals along (ax, ay) and (bx, by) (from each support
// to the disk's centre) can carry its weight: (0, 1) = a n_a + b n_b with a, b >= 0.
bool holds(double ax, double ay, double bx, double by) {
  const double det = ax * by - ay * bx;  // Cramer's rule for a ax + b bx = 0, a ay + b by = 1
  if (det == 0.0) return false;
  const double a = -bx / det, b = ax / det;
  return a >= 0.0 && b >= 0.0;
}

}  // namespace

Deposit::Deposit(double width, double r_max) : width_(width), r_max_(r_max), col_w_(std::max(2.0 * r_max, 1e-300)) {
  const double n = std::ceil(width / col_w_);
  columns_.resize(static_cast<std::size_t>(std::clamp(n, 1.0, 1e7)));
}

void Deposit::add(const DepositDisk& d) {
  const auto id = static_cast<std::uint32_t>(disks_.size());
  disks_.push_back(d);
  if (d.r > r_max_) {
    big_.push_back(id);
    return;
  }
  const double c = std::floor(d.x / col_w_);
  columns_[static_cast<std::size_t>(std::clamp(c, 0.0, static_cast<double>(columns_.size() - 1)))].push_back(id);
}

template <class F>
void Deposit::for_candidates(double x_lo, double x_hi, F&& f) const {
  const double last = static_cast<double>(columns_.size() - 1);
  const auto c0 = static_cast<std::size_t>(std::clamp(std::floor(x_lo / col_w_), 0.0, last));
  const auto c1 = static_cast<std::size_t>(std::clamp(std::floor(x_hi / col_w_), 0.0, last));
  for (std::size_t c = c0; c <= c1; ++c)
    for (const std::uint32_t k : columns_[c]) f(k);
  for (const std::uint32_t k : big_) f(k);
}

void Deposit::place_at(double x, double r) { add({x, r, r}); }

double Deposit::fall(double x, double r, double y_top, Support& s) const {
  double best = r;  // the floor
  s = Support{0, 0};
  for_candidates(x - r - r_max_, x + r + r_max_, [&](std::uint32_t k) {
    const DepositDisk& d = disks_[k];
    const double reach = r + d.r, dx = x - d.x;
    if (std::abs(dx) >= reach) return;
    const double y = d.y + std::sqrt(reach * reach - dx * dx);
    if (y > y_top + 1e-9 * reach) return;  // beside or above the falling disk, not below it
    if (y > best) {
      best = y;
      s = Support{3, k};
    }
  });
  return best;
}

DepositDisk Deposit::drop(double x_in, double r) {
  double x = std::clamp(x_in, r, width_ - r);
  double y_top = std::numeric_limits<double>::infinity();
  Support s;
  double y = fall(x, r, y_top, s);
  for (int move = 0; move < max_moves && s.kind == 3; ++move) {
    // Roll over disk j, downhill, on the circle of radius R about its centre.
    const DepositDisk j = disks_[s.disk];
    const std::size_t jid = s.disk;
    const double R = r + j.r;
    const double dir = x >= j.x ? 1.0 : -1.0;
    const double th0 = std::atan2(dir * (x - j.x), y - j.y);
    if (th0 >= half_pi) {  // at or below j's equator: j does not hold it
      y_top = y - 1e-12 * R;
      y = fall(x, r, y_top, s);
      continue;
    }
    double th = half_pi;
    Support hit{-1, 0};
    const double x_wall = dir > 0 ? width_ - r : r;
    const double sw = dir * (x_wall - j.x) / R;
    if (sw >= 0 && sw <= 1) {
      const double t = std::asin(sw);
      if (t > th0 && t < th) {
        th = t;
        hit = Support{dir > 0 ? 2 : 1, 0};
      }
    }
    const double cf = (r - j.y) / R;
    if (cf >= 0 && cf < 1) {
      const double t = std::acos(cf);
      if (t > th0 && t < th) {
        th = t;
        hit = Support{0, 0};
      }
    }
    for_candidates(j.x - R - r - r_max_, j.x + R + r + r_max_, [&](std::uint32_t k) {
      if (k == jid) return;
      const DepositDisk& d = disks_[k];
      const double Rk = r + d.r, ex = d.x - j.x, ey = d.y - j.y;
      const double dist = std::sqrt(ex * ex + ey * ey);
      if (!(dist > 0) || dist >= R + Rk || dist <= std::abs(R - Rk)) return;
      const double a = (R * R - Rk * Rk + dist * dist) / (2 * dist);
      const double h = std::sqrt(std::max(0.0, R * R - a * a));
      const double ux = ex / dist, uy = ey / dist;
      for (const double sign : {1.0, -1.0}) {
        const double px = a * ux - sign * h * uy, py = a * uy + sign * h * ux;
        const double t = std::atan2(dir * px, py);
        if (t > th0 + 1e-12 && t < th) {
          th = t;
          hit = Support{3, k};
        }
      }
    });
    const double px = j.x + dir * R * std::sin(th), py = j.y + R * std::cos(th);
    if (hit.kind < 0) {  // rolled to j's equator: fall from there
      x = px;
      y_top = py - 1e-12 * R;
      y = fall(x, r, y_top, s);
      continue;
    }
    x = px;
    y = py;
    if (hit.kind != 3) {  // the floor or a wall holds it against j
      s = hit;
      break;
    }
    const DepositDisk& k = disks_[hit.disk];
    if (holds(x - j.x, y - j.y, x - k.x, y - k.y)) {  // cradled by the two disks
      s = Support{-1, 0};
      break;
    }
    s = hit;  // both supports on one side: roll on over the new one
  }
  const DepositDisk placed{x, y, r};
  add(placed);
  return placed;
}

}  // namespace grainflow
