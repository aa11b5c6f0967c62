// Neighbour searches. Each fills a half CSR candidate list (row/partner of a PairListT) with
// every pair closer than r_i + r_j + skin, partners ascending; all must give the same set.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "engine/core/executor.hpp"
#include "engine/core/pair_list.hpp"
#include "engine/core/particles.hpp"

namespace grainflow {

enum class DetectorKind { all_pairs, verlet_list, cells };
enum class CellInsertion { counting, concurrent };

// Registries: the names a user types.
inline constexpr std::array<std::pair<const char*, DetectorKind>, 3> detector_names{
    {{"all-pairs", DetectorKind::all_pairs},
     {"verlet-list", DetectorKind::verlet_list},
     {"cells", DetectorKind::cells}}};
inline constexpr std::array<std::pair<const char*, CellInsertion>, 2> cell_insertion_names{
    {{"counting", CellInsertion::counting}, {"concurrent", CellInsertion::concurrent}}};
inline const char* to_string(DetectorKind d) {
  for (const auto& [name, kind] : detector_names)
    if (kind == d) return name;
  return "?";
}
inline const char* to_string(CellInsertion c) { return c == CellInsertion::counting ? "counting" : "concurrent"; }

// Limits of the cell grid: at most this many cells per grain (a sparse gas must not make
// millions of empty cells), and at most this many cells along an axis (a grain flung far away
// in an open box), so that cell counts stay far inside 32 bits.
inline constexpr double max_cells_per_grain = 4.0;
inline constexpr double min_cells = 64.0;
inline constexpr double max_cells_per_axis = 1 << 20;
// Grains larger than this times the median radius are kept out of the cells (see CellGrid).
inline constexpr double large_grain_factor = 2.0;
// Cells per block of the per-cell loops of concurrent insertion.
inline constexpr std::size_t cell_clear_block = 4096, cell_sort_block = 256;

// The pair test shared by every search. With skin == 0 it is exactly the contact test used by
// detect (distance < r_i + r_j), so the all-pairs list equals the contact set.
template <int D>
inline bool within_reach(const Vec<D>& d, double reach) {
  return std::sqrt(d.squaredNorm()) < reach;
}

// O(N^2): every pair j > i (the paper's "simplest", and the Verlet list's builder).
template <int D>
void build_all_pairs(const Particles<D>& p, double skin, Executor& exec, std::size_t grain, PairListT<D>& out);

// Linked cells sized for the small grains; grains larger than twice the median radius are
// kept out of the cells and searched with a wider stencil, so one intruder does not inflate
// the cell size for everyone.
template <int D>
class CellGrid {
 public:
  explicit CellGrid(const Particles<D>& p);
  // The large grains of a new particle set (a domain's grains after a rebuild); the buffers stay.
  void classify(const Particles<D>& p);
  void build_pairs(const Particles<D>& p, double skin, CellInsertion insertion, Executor& exec, std::size_t grain,
                   PairListT<D>& out);
  std::size_t cell_count() const {
    std::size_t c = 1;
    for (int d = 0; d < D; ++d) c *= static_cast<std::size_t>(n_[d]);
    return c;
  }
  const std::vector<std::uint32_t>& large() const { return large_; }
  double cell_size() const { return h_; }

 private:
  void bin(const Particles<D>& p, CellInsertion insertion, Executor& exec, std::size_t grain);
  std::vector<std::uint32_t> large_;  // ids of large grains, ascending
  std::vector<std::uint8_t> is_large_;
  double r_small_max_ = 0.0;
  double h_ = 1.0;
  std::array<double, D> lo_{};
  std::array<int, D> n_{};
  std::vector<std::uint32_t> cell_of_;          // per particle (small ones)
  std::vector<std::array<int, D>> cell_coord_;  // and its cell's coordinates
  std::vector<std::uint32_t> cell_start_;       // ncells + 1
  std::vector<std::uint32_t> cell_items_;       // particle ids, ascending within a cell
  std::vector<std::uint32_t> scratch_;
  std::array<std::vector<double>, D> cell_x_;  // small grains' positions in cell_items_ order
  std::vector<double> cell_r_;                 // and their radii
  struct ConcurrentCells;                      // one tbb::concurrent_vector per cell, kept across rebuilds
  std::shared_ptr<ConcurrentCells> concurrent_;
  // One pass over the stencil: each thread appends its rows' candidates to its own buffer (kept
  // across rebuilds), each particle remembers where its row is, and a copy builds the list.
  struct RowBuffer;
  struct RowBuffers;
  std::shared_ptr<RowBuffers> rows_;
  std::vector<const std::vector<std::uint32_t>*> row_src_;  // per particle: the buffer of its row
  std::vector<std::uint32_t> row_at_;                       // per particle: its row's offset there
};

}  // namespace grainflow
