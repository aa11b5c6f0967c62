// Small fixed-size vector types for D dimensions (Eigen), and the rotation types that differ
// between 2D (a scalar angle and spin) and 3D (vectors).
#pragma once

#include <Eigen/Core>

namespace grainflow {

template <int D>
using Vec = Eigen::Matrix<double, D, 1>;

// Rotational state: angle / angular velocity / torque. Scalar about z in 2D, a vector in 3D.
template <int D>
struct SpinTraits;
template <>
struct SpinTraits<2> {
  using type = double;
  static constexpr type zero() { return 0.0; }
};
template <>
struct SpinTraits<3> {
  using type = Eigen::Vector3d;
  static type zero() { return type::Zero(); }
};
template <int D>
using Spin = typename SpinTraits<D>::type;

// omega x a : velocity of a point at offset a from a centre spinning with omega.
inline Vec<2> spin_cross(double omega, const Vec<2>& a) { return Vec<2>(-omega * a.y(), omega * a.x()); }
inline Vec<3> spin_cross(const Eigen::Vector3d& omega, const Vec<3>& a) { return omega.cross(a); }

// a x f : torque of force f applied at offset a.
inline double torque_of(const Vec<2>& a, const Vec<2>& f) { return a.x() * f.y() - a.y() * f.x(); }
inline Eigen::Vector3d torque_of(const Vec<3>& a, const Vec<3>& f) { return a.cross(f); }

inline double spin_norm2(double w) { return w * w; }
inline double spin_norm2(const Eigen::Vector3d& w) { return w.squaredNorm(); }

}  // namespace grainflow
