// Structure-of-arrays particle storage: one contiguous array per field. Index i is the
// particle's id (particles are never reordered), so "id order" is index order. (A domain
// decomposition will need a separate id array and ghost rows; see docs/DESIGN-NOTES.md.)
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "engine/core/math.hpp"
#include "engine/core/vec.hpp"

namespace grainflow {

enum class ParticleType : std::uint8_t { grain = 0, intruder = 1 };

template <int D>
struct Particles {
  using V = Vec<D>;
  using S = Spin<D>;
  // Kinematics. Gear stores the 2nd..5th time derivatives (unscaled) in d2..d5; velocity
  // Verlet uses d2 only, and its simulation frees d3..d5 and q3..q5 (drop_gear_derivatives:
  // 144 B per sphere; the checkpoint and the domains' transfers read them as zeros).
  std::vector<V> x, v, d2, d3, d4, d5;
  std::vector<S> q, w, q2, q3, q4, q5;  // angle, angular velocity, its derivatives
  // Accumulated force and torque of the current step (contacts + walls + gravity).
  std::vector<V> f;
  std::vector<S> tau;
  // 3D: the orientation as a unit quaternion (w, x, y, z), advanced with the angular velocity
  // after each step's correction and kept normalised (outputs, future non-spherical grains);
  // empty in 2D, where the angle q is the orientation.
  std::vector<std::array<double, 4>> orientation;
  // Constant properties.
  std::vector<double> radius, mass, inv_mass, inertia, inv_inertia;
  std::vector<ParticleType> type;
  std::vector<std::uint8_t> material;  // index into the run's materials (0: [material])

  std::size_t size() const { return x.size(); }
  // Whether d3..d5 and q3..q5 are held (one per particle), or were dropped (empty).
  bool has_gear_derivatives() const { return d3.size() == x.size(); }
  void drop_gear_derivatives() {
    if (x.empty()) return;  // (an empty set keeps them: add() fills them again)
    for (auto* a : {&d3, &d4, &d5}) std::vector<V>().swap(*a);
    for (auto* a : {&q3, &q4, &q5}) std::vector<S>().swap(*a);
  }

  void add(const V& pos, const V& vel, S omega, double r, double density, ParticleType t, std::uint8_t mat = 0) {
    const V zv = V::Zero();
    const S zs = SpinTraits<D>::zero();
    const bool gear = has_gear_derivatives();
    x.push_back(pos);
    v.push_back(vel);
    for (auto* a : {&d2, &f}) a->push_back(zv);
    if (gear)
      for (auto* a : {&d3, &d4, &d5}) a->push_back(zv);
    q.push_back(zs);
    w.push_back(omega);
    if constexpr (D == 3) orientation.push_back({1.0, 0.0, 0.0, 0.0});
    for (auto* a : {&q2, &tau}) a->push_back(zs);
    if (gear)
      for (auto* a : {&q3, &q4, &q5}) a->push_back(zs);
    radius.push_back(r);
    for (auto* a : {&mass, &inv_mass, &inertia, &inv_inertia}) a->push_back(0.0);
    set_density(size() - 1, density);
    type.push_back(t);
    material.push_back(mat);
  }
  // Mass and moment of inertia of particle i from its radius and a density (per area in 2D,
  // per volume in 3D).
  void set_density(std::size_t i, double density) {
    const double r = radius[i];
    const double m = D == 2 ? density * pi * r * r : density * 4.0 / 3.0 * pi * r * r * r;
    // Disk: I = m r^2 / 2; sphere: 2/5 m r^2.
    const double inertia_factor = D == 2 ? 0.5 : 0.4;
    mass[i] = m;
    inv_mass[i] = 1.0 / m;
    inertia[i] = inertia_factor * m * r * r;
    inv_inertia[i] = 1.0 / (inertia_factor * m * r * r);
  }
};

}  // namespace grainflow
