// Snapshot of one output frame (owned by the VTK writers, which io feeds; so io -> io/vtk only): plain copies of what
// the writers need, so a frame can be written on another thread while the simulation goes on. Always 3 components (z =
// 0 in 2D).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace grainflow::io {

struct GrainFrame {
  std::vector<std::int64_t> id;
  std::vector<std::array<double, 3>> position;
  std::vector<double> radius;
  std::vector<std::array<double, 3>> velocity;
  std::vector<std::array<double, 3>> angular_velocity;  // (0, 0, omega) in 2D
  std::vector<std::array<double, 3>> force;
  std::vector<std::int32_t> coordination;  // number of active contacts
  std::vector<std::uint8_t> type;          // 0 grain, 1 intruder
  // Optional (empty: not written).
  std::vector<double> angle;                       // rotation angle about z (2D)
  std::vector<std::array<double, 4>> orientation;  // unit quaternion w, x, y, z (3D)
  std::vector<std::array<double, 9>> stress;       // Love-Weber stress, row-major 3x3 (see make_frame)
};

// The box as line segments at its current, shaken position (3D: the cuboid's edges).
struct BoxFrame {
  std::vector<std::array<double, 3>> a;  // segment start
  std::vector<std::array<double, 3>> b;  // segment end
  std::vector<std::int32_t> wall;        // 0 bottom, 1 top, 2 left, 3 right
};

// One line cell per active grain-grain contact, between the two centres.
struct ContactFrame {
  std::vector<std::int32_t> i;  // index into GrainFrame arrays
  std::vector<std::int32_t> j;
  std::vector<double> normal_force;      // magnitude
  std::vector<double> tangential_force;  // magnitude
  std::vector<double> overlap;
  std::vector<std::uint8_t> sliding;  // 1 when the Coulomb cap is active
  // Optional vectors (empty: not written): the force on i and its normal and tangential parts,
  // and the branch vector x_j - x_i.
  std::vector<std::array<double, 3>> force, normal_force_vector, tangential_force_vector, branch;
};

// One vertex per grain-wall contact, at the contact point on the wall.
struct WallContactFrame {
  std::vector<std::array<double, 3>> point;
  std::vector<std::int32_t> grain;           // index into GrainFrame arrays
  std::vector<std::int32_t> wall;            // 0 bottom, 1 top, 2 left, 3 right (3D: 4 back, 5 front)
  std::vector<std::array<double, 3>> force;  // on the grain
  std::vector<double> normal_force;
  std::vector<double> tangential_force;
  std::vector<double> overlap;
};

struct Frame {
  std::int64_t step = 0;
  double time = 0.0;
  GrainFrame grains;
  BoxFrame box;
  ContactFrame contacts;
  WallContactFrame wall_contacts;
};

}  // namespace grainflow::io
