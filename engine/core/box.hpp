// The rectangular box in D dimensions: which walls exist, where they are at rest, and the
// prescribed shaking along the vertical axis (y, the axis of gravity)
// y_box(t) = A sin(omega (t - t0)) with position, velocity and acceleration analytic.
#pragma once

#include <array>
#include <cmath>

#include "engine/core/math.hpp"
#include "engine/core/vec.hpp"

namespace grainflow {

// 2D: bottom, top, left, right; 3D adds back (z = 0) and front (z = depth).
enum WallId : int { wall_bottom = 0, wall_top = 1, wall_left = 2, wall_right = 3, wall_back = 4, wall_front = 5 };
template <int D>
inline constexpr int wall_count = 2 * D;
inline constexpr int max_walls = 6;

// With start phase phi (default 0): y = A [sin(omega tau + 2 pi phi) - sin(2 pi phi)], tau = t - t0,
// so phi = 0 is exactly A sin(omega t) and phi = 3/4 starts from rest (no velocity kick).
struct Shaking {
  double amplitude = 0.0;    // A
  double omega = 0.0;        // angular frequency, 2 pi / period
  double start_time = 0.0;   // t0: the box rests before it
  double start_angle = 0.0;  // 2 pi phi
  double offset(double t) const {
    return t < start_time ? 0.0
                          : amplitude * (std::sin(omega * (t - start_time) + start_angle) - std::sin(start_angle));
  }
  double velocity(double t) const {
    return t < start_time ? 0.0 : amplitude * omega * std::cos(omega * (t - start_time) + start_angle);
  }
  double acceleration(double t) const {
    return t < start_time ? 0.0 : -amplitude * omega * omega * std::sin(omega * (t - start_time) + start_angle);
  }
  // Phase in [0, 1) and cycle number since start (0 before).
  double phase(double t) const;
  long cycle(double t) const;
  // Phase of the sine in cycles (the trace's phase column counts in these), -1 before start.
  double cycles(double t) const {
    if (omega == 0.0 || t < start_time) return -1.0;
    return (omega * (t - start_time) + start_angle) / (2.0 * pi);
  }
};

// A plane wall in D dimensions: points x with (x - point) . normal >= 0 are inside.
template <int D>
struct Wall {
  Vec<D> point;
  Vec<D> normal;
  Vec<D> velocity;
};

template <int D>
struct Box {
  static constexpr int walls = wall_count<D>;
  // Interior [0, width] x [0, height] (x [0, depth] in 3D) at rest.
  double width = 0.0, height = 0.0, depth = 0.0;
  std::array<bool, walls> enabled = default_walls();
  Shaking shaking;

  static constexpr std::array<bool, walls> default_walls() {
    std::array<bool, walls> e{};
    for (int w = 0; w < walls; ++w) e[w] = w != wall_top;
    return e;
  }
  bool any_wall() const {
    for (bool e : enabled)
      if (e) return true;
    return false;
  }
  bool closed() const {
    for (bool e : enabled)
      if (!e) return false;
    return true;
  }
  // Wall w at time t (the whole box moves vertically).
  Wall<D> wall(int w, double t) const {
    const double dy = shaking.offset(t), vy = shaking.velocity(t);
    Wall<D> out;
    out.velocity = Vec<D>::Zero();
    out.velocity[1] = vy;
    out.point = Vec<D>::Zero();
    out.point[1] = dy;
    out.normal = Vec<D>::Zero();
    switch (w) {
      case wall_bottom:
        out.normal[1] = 1.0;
        break;
      case wall_top:
        out.point[1] = height + dy;
        out.normal[1] = -1.0;
        break;
      case wall_left:
        out.normal[0] = 1.0;
        break;
      case wall_right:
        out.point[0] = width;
        out.normal[0] = -1.0;
        break;
      case wall_back:
        out.normal[D - 1] = 1.0;
        break;
      default:
        out.point[D - 1] = depth;
        out.normal[D - 1] = -1.0;
        break;
    }
    return out;
  }
  double floor_y(double t) const { return shaking.offset(t); }
};

inline double Shaking::phase(double t) const {
  if (t < start_time || omega == 0.0) return 0.0;
  // Phase of the sine: 0 at the centre going up, 1/4 at the top, 3/4 at the bottom.
  const double c = (omega * (t - start_time) + start_angle) / (2.0 * pi);
  return c - std::floor(c);
}
inline long Shaking::cycle(double t) const {
  if (t < start_time || omega == 0.0) return 0;
  return static_cast<long>(std::floor(omega * (t - start_time) / (2.0 * pi)));
}

}  // namespace grainflow
