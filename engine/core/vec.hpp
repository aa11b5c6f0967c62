// Small fixed-size vector types for D dimensions (Eigen), and the rotation types that differ
// between 2D (a scalar angle and spin about z) and 3D (vectors).
#pragma once

#include <vector>

#include <Eigen/Core>

namespace grainflow {

template <int D>
using Vec = Eigen::Matrix<double, D, 1>;

// Rotational degrees of freedom: 1 in 2D (about z), 3 in 3D.
template <int D>
inline constexpr int rot_dofs = D == 2 ? 1 : 3;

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

// The flat view of a state array: D doubles per particle (or rot_dofs for a spin).
// (Vec<D> is D contiguous doubles; reinterpret, not data()->data(): the array may be empty.)
template <int D>
inline double* flat(std::vector<Vec<D>>& a) {
  static_assert(sizeof(Vec<D>) == D * sizeof(double));
  return reinterpret_cast<double*>(a.data());
}
template <int D>
inline const double* flat(const std::vector<Vec<D>>& a) {
  static_assert(sizeof(Vec<D>) == D * sizeof(double));
  return reinterpret_cast<const double*>(a.data());
}
inline double* flat(std::vector<double>& a) { return a.data(); }
inline const double* flat(const std::vector<double>& a) { return a.data(); }

}  // namespace grainflow
