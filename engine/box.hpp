// The rectangular box: which walls exist, where they are at rest, and the prescribed vertical
// shaking y_box(t) = A sin(omega (t - t0)) with position, velocity and acceleration analytic.
#pragma once

#include <array>
#include <cmath>

#include "engine/vec.hpp"

namespace grainflow {

enum WallId : int { wall_bottom = 0, wall_top = 1, wall_left = 2, wall_right = 3, wall_count = 4 };

// With start phase phi (default 0): y = A [sin(omega tau + 2 pi phi) - sin(2 pi phi)], tau = t - t0,
// so phi = 0 is exactly A sin(omega t) and phi = 3/4 starts from rest (no velocity kick).
struct Shaking {
  double amplitude = 0.0;  // A
  double omega = 0.0;      // angular frequency, 2 pi / period
  double start_time = 0.0; // t0: the box rests before it
  double start_angle = 0.0; // 2 pi phi
  double offset(double t) const {
    return t < start_time ? 0.0 : amplitude * (std::sin(omega * (t - start_time) + start_angle) - std::sin(start_angle));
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
};

// A plane wall in D dimensions: points x with (x - point) . normal >= 0 are inside.
template <int D>
struct Wall {
  Vec<D> point;
  Vec<D> normal;
  Vec<D> velocity;
};

struct Box {
  double width = 0.0, height = 0.0;  // box interior [0, width] x [0, height] at rest
  std::array<bool, wall_count> enabled{true, false, true, true};
  Shaking shaking;

  bool any_wall() const { return enabled[0] || enabled[1] || enabled[2] || enabled[3]; }
  bool closed() const { return enabled[0] && enabled[1] && enabled[2] && enabled[3]; }
  // Wall w at time t (2D; the whole box moves vertically).
  Wall<2> wall(int w, double t) const {
    const double dy = shaking.offset(t), vy = shaking.velocity(t);
    Wall<2> out;
    out.velocity = Vec<2>(0.0, vy);
    switch (w) {
      case wall_bottom: out.point = Vec<2>(0.0, dy); out.normal = Vec<2>(0.0, 1.0); break;
      case wall_top: out.point = Vec<2>(0.0, height + dy); out.normal = Vec<2>(0.0, -1.0); break;
      case wall_left: out.point = Vec<2>(0.0, dy); out.normal = Vec<2>(1.0, 0.0); break;
      default: out.point = Vec<2>(width, dy); out.normal = Vec<2>(-1.0, 0.0); break;
    }
    return out;
  }
  double floor_y(double t) const { return shaking.offset(t); }
};

inline double Shaking::phase(double t) const {
  if (t < start_time || omega == 0.0) return 0.0;
  // Phase of the sine: 0 at the centre going up, 1/4 at the top, 3/4 at the bottom.
  const double c = (omega * (t - start_time) + start_angle) / (2.0 * 3.14159265358979323846);
  return c - std::floor(c);
}
inline long Shaking::cycle(double t) const {
  if (t < start_time || omega == 0.0) return 0;
  return static_cast<long>(std::floor(omega * (t - start_time) / (2.0 * 3.14159265358979323846)));
}

}  // namespace grainflow
