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

}  // namespace grainflow
