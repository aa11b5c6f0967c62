// The "poured" layout: gravitational deposition of disks, one at a time, into a box with a
// floor at y = 0 and side walls at x = 0 and x = width (steepest descent, after Visscher &
// Bolsterli, Nature 239, 504 (1972); the 2D form as in Jullien & Meakin, Europhys. Lett. 4,
// 1385 (1987)). Each disk is dropped at its x, falls until it touches the floor or a disk
// already placed, then rolls down over that disk until a second contact (disk, wall or floor)
// holds it: two disks whose contact normals can carry its weight without friction, a disk and
// a wall, or the floor. Disks that are placed
// never overlap; the run's settle stage then lets the pile build its contact forces.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace grainflow {

struct DepositDisk {
  double x = 0, y = 0, r = 0;
};

class Deposit {
 public:
  // width: distance between the side walls; r_max: the largest radius of the small grains
  // (sizes the column buckets; larger disks are kept apart and always tested).
  Deposit(double width, double r_max);
  // Places a disk resting at the bottom centre (the intruder), without rolling.
  void place_at(double x, double r);
  // Drops a disk of radius r at abscissa x (clamped to [r, width - r]); returns where it rests.
  DepositDisk drop(double x, double r);
  const std::vector<DepositDisk>& disks() const { return disks_; }

 private:
  struct Support {
    int kind = -1;  // 0 floor, 1 left wall, 2 right wall, 3 disk
    std::size_t disk = 0;
  };
  void add(const DepositDisk& d);
  // The highest resting height at abscissa x not above y_top, and what it rests on.
  double fall(double x, double r, double y_top, Support& s) const;
  template <class F>
  void for_candidates(double x_lo, double x_hi, F&& f) const;

  double width_, r_max_, col_w_;
  std::vector<DepositDisk> disks_;
  std::vector<std::vector<std::uint32_t>> columns_;
  std::vector<std::uint32_t> big_;
};

}  // namespace grainflow
