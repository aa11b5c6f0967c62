// Linked-cell candidate search ("Verlet cells"). Grains are binned either by a counting sort
// or from a parallel loop into one tbb::concurrent_vector per cell (no lock, no barrier),
// each cell then sorted by id so the candidate order never depends on scheduling.
#include <algorithm>
#include <cmath>

#include <oneapi/tbb/concurrent_vector.h>
#include <oneapi/tbb/enumerable_thread_specific.h>

#include "algorithms/detection/detection.hpp"

namespace grainflow {

namespace {
// Cell coordinate in [0, n): a non-finite position (a run about to be stopped by the guards)
// lands in cell 0 instead of overflowing.
int clamp_cell(double c, int n) {
  if (!(c >= 0.0)) return 0;
  if (!(c < static_cast<double>(n))) return n - 1;
  return static_cast<int>(c);
}
int clamp_index(double c, int n) { return clamp_cell(std::floor(c), n); }
}  // namespace

template <int D>
struct CellGrid<D>::ConcurrentCells {
  std::vector<tbb::concurrent_vector<std::uint32_t>> cells;
};

template <int D>
struct CellGrid<D>::RowBuffers {
  tbb::enumerable_thread_specific<std::vector<std::uint32_t>> local;
};

template <int D>
CellGrid<D>::CellGrid(const Particles<D>& p) {
  classify(p);
}

template <int D>
void CellGrid<D>::classify(const Particles<D>& p) {
  const std::size_t n = p.size();
  large_.clear();
  r_small_max_ = 0.0;
  std::vector<double> r(p.radius.begin(), p.radius.end());
  double median = 0.0;
  if (n) {
    std::nth_element(r.begin(), r.begin() + static_cast<long>(n / 2), r.end());
    median = r[n / 2];
  }
  is_large_.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (p.radius[i] > large_grain_factor * median) {
      is_large_[i] = 1;
      large_.push_back(static_cast<std::uint32_t>(i));
    } else {
      r_small_max_ = std::max(r_small_max_, p.radius[i]);
    }
  }
  cell_of_.assign(n, 0);
  n_.fill(1);
}

template <int D>
void CellGrid<D>::bin(const Particles<D>& p, CellInsertion insertion, Executor& exec, std::size_t grain) {
  const std::size_t n = p.size();
  const std::size_t ncell = cell_count();
  exec.for_blocks(n, grain, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      if (is_large_[i]) continue;
      std::uint32_t c = 0;
      for (int d = D - 1; d >= 0; --d)
        c = c * static_cast<std::uint32_t>(n_[d]) +
            static_cast<std::uint32_t>(clamp_cell((p.x[i][d] - lo_[d]) / h_, n_[d]));
      cell_of_[i] = c;
    }
  });
  cell_start_.assign(ncell + 1, 0);
  if (insertion == CellInsertion::counting) {
    for (std::size_t i = 0; i < n; ++i)
      if (!is_large_[i]) ++cell_start_[cell_of_[i] + 1];
    for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    cell_items_.resize(cell_start_[ncell]);
    scratch_.assign(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i)  // ascending i: cells come out sorted by id
      if (!is_large_[i]) cell_items_[scratch_[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
    return;
  }
  if (!concurrent_) concurrent_ = std::make_shared<ConcurrentCells>();
  auto& cc = concurrent_->cells;
  if (cc.size() < ncell) cc.resize(ncell);
  exec.for_blocks(ncell, cell_clear_block, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) cc[c].clear();
  });
  exec.for_blocks(n, grain, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i)
      if (!is_large_[i]) cc[cell_of_[i]].push_back(static_cast<std::uint32_t>(i));
  });
  exec.for_blocks(ncell, cell_sort_block, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) {
      std::sort(cc[c].begin(), cc[c].end());
      cell_start_[c + 1] = static_cast<std::uint32_t>(cc[c].size());
    }
  });
  for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.resize(cell_start_[ncell]);
  exec.for_blocks(ncell, cell_sort_block, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) std::copy(cc[c].begin(), cc[c].end(), cell_items_.begin() + cell_start_[c]);
  });
}

template <int D>
void CellGrid<D>::build_pairs(const Particles<D>& p, double skin, CellInsertion insertion, Executor& exec,
                              std::size_t grain, PairListT<D>& out) {
  const std::size_t n = p.size();
  // Grid over the small grains' bounding box, cell edge = largest small diameter + skin.
  std::array<double, D> lo, hi;
  lo.fill(1e300);
  hi.fill(-1e300);
  std::size_t n_small = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (is_large_[i]) continue;
    bool finite = true;
    for (int d = 0; d < D; ++d) finite = finite && std::isfinite(p.x[i][d]);
    if (!finite) continue;
    ++n_small;
    for (int d = 0; d < D; ++d) {
      lo[d] = std::min(lo[d], p.x[i][d]);
      hi[d] = std::max(hi[d], p.x[i][d]);
    }
  }
  if (n_small == 0) lo.fill(0.0), hi.fill(0.0);
  h_ = 2.0 * r_small_max_ + skin;
  if (!(h_ > 0)) h_ = 1.0;
  // A sparse gas must not make millions of empty cells.
  double volume = hi[0] - lo[0] + h_;
  for (int d = 1; d < D; ++d) volume *= hi[d] - lo[d] + h_;
  double cell_volume = h_ * h_;
  for (int d = 2; d < D; ++d) cell_volume *= h_;
  const double max_cells = max_cells_per_grain * static_cast<double>(n_small) + min_cells;
  if (volume / cell_volume > max_cells) h_ = D == 2 ? std::sqrt(volume / max_cells) : std::cbrt(volume / max_cells);
  for (int d = 0; d < D; ++d) h_ = std::max(h_, (hi[d] - lo[d]) / (max_cells_per_axis - 1));
  bool ok = true;
  for (int d = 0; d < D; ++d) {
    lo_[d] = lo[d];
    n_[d] = static_cast<int>(std::min(std::floor((hi[d] - lo[d]) / h_) + 1, max_cells_per_axis));
    ok = ok && n_[d] >= 1;
  }
  if (!ok) n_.fill(1);
  bin(p, insertion, exec, grain);

  // Visits candidates j > i of row i, in no particular order.
  auto visit = [&](std::size_t i, auto&& emit) {
    const Vec<D> xi = p.x[i];
    const double ri = p.radius[i];
    std::array<int, D> c0, c1;
    if (!is_large_[i]) {
      std::uint32_t c = cell_of_[i];
      for (int d = 0; d < D; ++d) {
        const int cd = static_cast<int>(c % static_cast<std::uint32_t>(n_[d]));
        c /= static_cast<std::uint32_t>(n_[d]);
        c0[d] = cd - 1;
        c1[d] = cd + 1;
      }
    } else {
      const double reach = ri + r_small_max_ + skin;
      for (int d = 0; d < D; ++d) {
        c0[d] = clamp_index((xi[d] - reach - lo_[d]) / h_, n_[d]);
        c1[d] = clamp_index((xi[d] + reach - lo_[d]) / h_, n_[d]);
      }
    }
    for (int d = 0; d < D; ++d) {
      c0[d] = std::max(c0[d], 0);
      c1[d] = std::min(c1[d], n_[d] - 1);
    }
    auto scan_cell = [&](std::size_t c) {
      for (std::uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
        const std::uint32_t j = cell_items_[k];
        if (j > i && within_reach<D>(xi - p.x[j], ri + p.radius[j] + skin)) emit(j);
      }
    };
    const std::size_t nx = static_cast<std::size_t>(n_[0]);
    if constexpr (D == 2) {
      for (int cy = c0[1]; cy <= c1[1]; ++cy)
        for (int cx = c0[0]; cx <= c1[0]; ++cx)
          scan_cell(static_cast<std::size_t>(cy) * nx + static_cast<std::size_t>(cx));
    } else {
      const std::size_t ny = static_cast<std::size_t>(n_[1]);
      for (int cz = c0[2]; cz <= c1[2]; ++cz)
        for (int cy = c0[1]; cy <= c1[1]; ++cy)
          for (int cx = c0[0]; cx <= c1[0]; ++cx)
            scan_cell((static_cast<std::size_t>(cz) * ny + static_cast<std::size_t>(cy)) * nx +
                      static_cast<std::size_t>(cx));
    }
    for (const std::uint32_t j : large_)
      if (j > i && within_reach<D>(xi - p.x[j], ri + p.radius[j] + skin)) emit(j);
  };

  // One visit per particle (the stencil scan is the cost): its sorted row goes to the calling
  // thread's buffer, then the rows are copied into place. The list is the same whoever scanned
  // which rows, so the results do not depend on the scheduling.
  if (!rows_) rows_ = std::make_shared<RowBuffers>();
  for (auto& buf : rows_->local) buf.clear();  // keeps the capacity: no allocation once warm
  row_src_.resize(n);
  row_at_.resize(n);
  out.row.assign(n + 1, 0);
  exec.for_blocks(n, grain, site_count_pairs, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t>& buf = rows_->local.local();
    for (std::size_t i = b; i < e; ++i) {
      const std::size_t at = buf.size();
      visit(i, [&](std::uint32_t j) { buf.push_back(j); });
      std::sort(buf.begin() + static_cast<std::ptrdiff_t>(at), buf.end());
      row_src_[i] = &buf;
      row_at_[i] = static_cast<std::uint32_t>(at);
      out.row[i + 1] = static_cast<std::uint32_t>(buf.size() - at);
    }
  });
  for (std::size_t i = 0; i < n; ++i) out.row[i + 1] += out.row[i];
  out.partner.resize(out.row[n]);
  exec.for_blocks(n, grain, site_fill_pairs, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const std::uint32_t* src = row_src_[i]->data() + row_at_[i];
      std::copy(src, src + (out.row[i + 1] - out.row[i]), out.partner.begin() + out.row[i]);
    }
  });
}

template class CellGrid<2>;
template class CellGrid<3>;

}  // namespace grainflow
