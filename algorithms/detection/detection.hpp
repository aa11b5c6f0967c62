// Neighbour searches. Each fills a half CSR candidate list (row/partner of a PairList) with
// every pair closer than r_i + r_j + skin, partners ascending; all must give the same set.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "engine/config.hpp"
#include "engine/executor.hpp"
#include "engine/pair_list.hpp"
#include "engine/particles.hpp"

namespace grainflow {

// The pair test shared by every search. With skin == 0 it is exactly the contact test used by
// detect (distance < r_i + r_j), so the all-pairs list equals the contact set.
inline bool within_reach(const Vec<2>& d, double reach) {
  return std::sqrt(d.squaredNorm()) < reach;
}

// O(N^2): every pair j > i (the paper's "simplest", and the Verlet list's builder).
void build_all_pairs(const Particles<2>& p, double skin, Executor& exec, std::size_t grain, PairList& out);

// Linked cells sized for the small grains; grains larger than twice the median radius are
// kept out of the cells and searched with a wider stencil, so one intruder does not inflate
// the cell size for everyone.
class CellGrid {
 public:
  explicit CellGrid(const Particles<2>& p);
  void build_pairs(const Particles<2>& p, double skin, CellInsertion insertion, Executor& exec, std::size_t grain,
                   PairList& out);
  std::size_t cell_count() const { return static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_); }
  const std::vector<std::uint32_t>& large() const { return large_; }
  double cell_size() const { return h_; }

 private:
  void bin(const Particles<2>& p, CellInsertion insertion, Executor& exec, std::size_t grain);
  std::vector<std::uint32_t> large_;  // ids of large grains, ascending
  std::vector<std::uint8_t> is_large_;
  double r_small_max_ = 0.0;
  double h_ = 1.0, x0_ = 0.0, y0_ = 0.0;
  int nx_ = 1, ny_ = 1;
  std::vector<std::uint32_t> cell_of_;     // per particle (small ones)
  std::vector<std::uint32_t> cell_start_;  // ncells + 1
  std::vector<std::uint32_t> cell_items_;  // particle ids, ascending within a cell
  std::vector<std::uint32_t> scratch_;
  struct ConcurrentCells;  // one tbb::concurrent_vector per cell, kept across rebuilds
  std::shared_ptr<ConcurrentCells> concurrent_;
};

}  // namespace grainflow
