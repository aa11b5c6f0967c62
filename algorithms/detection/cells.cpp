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

// One range of cell-ordered grains [kb, ke) against grain i at xi: each id is stored at
// dst[count], and count advances when the grain is a candidate (j > i, within_reach on the same
// differences as everywhere). No branch on the test, all in registers (a lambda capturing the
// grid by reference spilled them: +50 % time in the scan).
template <int D>
std::size_t scan_range(const std::uint32_t* __restrict ids, const std::array<const double*, D>& xs,
                       const double* __restrict r, std::uint32_t kb, std::uint32_t ke, const Vec<D>& xi, double ri,
                       double skin, std::uint32_t i, std::uint32_t* __restrict dst, std::size_t count) {
  const double* __restrict x0 = xs[0];
  const double* __restrict x1 = xs[1];
  const double* __restrict x2 = xs[D - 1];
  const double xi0 = xi[0], xi1 = xi[1], xi2 = xi[D - 1];
  for (std::uint32_t k = kb; k < ke; ++k) {
    const std::uint32_t j = ids[k];
    Vec<D> d;
    d[0] = xi0 - x0[k];
    d[1] = xi1 - x1[k];
    if constexpr (D == 3) d[2] = xi2 - x2[k];
    dst[count] = j;
    count += static_cast<std::size_t>((j > i) & within_reach<D>(d, ri + r[k] + skin));
  }
  return count;
}

}  // namespace

template <int D>
struct CellGrid<D>::ConcurrentCells {
  std::vector<tbb::concurrent_vector<std::uint32_t>> cells;
};

template <int D>
struct CellGrid<D>::RowBuffer {
  std::vector<std::uint32_t> ids;  // grows, never shrinks
  std::size_t used = 0;
};

template <int D>
struct CellGrid<D>::RowBuffers {
  tbb::enumerable_thread_specific<RowBuffer> local;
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
  cell_coord_.assign(n, {});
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
      for (int d = D - 1; d >= 0; --d) {
        const int cd = clamp_cell((p.x[i][d] - lo_[d]) / h_, n_[d]);
        cell_coord_[i][d] = cd;
        c = c * static_cast<std::uint32_t>(n_[d]) + static_cast<std::uint32_t>(cd);
      }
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

  // The small grains' positions and radii in cell order (cell_items_'s order): the stencil
  // scan reads them contiguously instead of gathering p.x[j] and p.radius[j].
  const std::size_t m = cell_items_.size();
  for (int d = 0; d < D; ++d) cell_x_[d].resize(m);
  cell_r_.resize(m);
  exec.for_blocks(m, grain, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      const std::uint32_t j = cell_items_[k];
      for (int d = 0; d < D; ++d) cell_x_[d][k] = p.x[j][d];
      cell_r_[k] = p.radius[j];
    }
  });

  // The stencil of row i as runs of consecutive cells (a run is one row of cells along x, so its
  // grains are one range of cell_items_): at most 3^(D-1) ranges for a small grain.
  const std::size_t nx = static_cast<std::size_t>(n_[0]);
  auto stencil = [&](std::size_t i, auto&& range) {
    std::array<int, D> c0, c1;
    if (!is_large_[i]) {
      for (int d = 0; d < D; ++d) {
        c0[d] = cell_coord_[i][d] - 1;
        c1[d] = cell_coord_[i][d] + 1;
      }
    } else {
      const double reach = p.radius[i] + r_small_max_ + skin;
      for (int d = 0; d < D; ++d) {
        c0[d] = clamp_index((p.x[i][d] - reach - lo_[d]) / h_, n_[d]);
        c1[d] = clamp_index((p.x[i][d] + reach - lo_[d]) / h_, n_[d]);
      }
    }
    for (int d = 0; d < D; ++d) {
      c0[d] = std::max(c0[d], 0);
      c1[d] = std::min(c1[d], n_[d] - 1);
    }
    const auto run = [&](std::size_t base) {
      range(cell_start_[base + static_cast<std::size_t>(c0[0])],
            cell_start_[base + static_cast<std::size_t>(c1[0]) + 1]);
    };
    if constexpr (D == 2) {
      for (int cy = c0[1]; cy <= c1[1]; ++cy) run(static_cast<std::size_t>(cy) * nx);
    } else {
      const std::size_t ny = static_cast<std::size_t>(n_[1]);
      for (int cz = c0[2]; cz <= c1[2]; ++cz)
        for (int cy = c0[1]; cy <= c1[1]; ++cy)
          run((static_cast<std::size_t>(cz) * ny + static_cast<std::size_t>(cy)) * nx);
    }
  };

  // Row i's candidates j > i, in no particular order, written at the end of the thread's
  // buffer (grown first to hold every grain of the stencil and every large grain); returns their
  // count. The test is within_reach on the same differences as everywhere, written without a
  // branch: each grain is stored, and the count advances when it is a candidate.
  std::array<const double*, D> xs;
  for (int d = 0; d < D; ++d) xs[d] = cell_x_[d].data();
  const std::uint32_t* ids = cell_items_.data();
  auto room_for = [](RowBuffer& buf, std::size_t r) {
    if (buf.ids.size() < buf.used + r) buf.ids.resize(std::max(buf.used + r, 2 * buf.ids.size()));
    return buf.ids.data() + buf.used;
  };
  auto scan_large = [&](std::size_t i, std::uint32_t* dst, std::size_t count) {
    for (const std::uint32_t j : large_) {
      dst[count] = j;
      count += static_cast<std::size_t>((j > i) & within_reach<D>(p.x[i] - p.x[j], p.radius[i] + p.radius[j] + skin));
    }
    return count;
  };
  // A small grain's stencil is at most 3^(D-1) ranges: found once, then sized and scanned.
  auto visit_small = [&](std::size_t i, RowBuffer& buf) {
    std::array<std::uint32_t, D == 2 ? 6 : 18> runs;
    int nr = 0;
    std::size_t r = large_.size();
    stencil(i, [&](std::uint32_t kb, std::uint32_t ke) {
      runs[2 * nr] = kb;
      runs[2 * nr + 1] = ke;
      ++nr;
      r += ke - kb;
    });
    std::uint32_t* dst = room_for(buf, r);
    const Vec<D> xi = p.x[i];
    const double ri = p.radius[i];
    const auto ii = static_cast<std::uint32_t>(i);
    std::size_t count = 0;
    for (int q = 0; q < nr; ++q)
      count = scan_range<D>(ids, xs, cell_r_.data(), runs[2 * q], runs[2 * q + 1], xi, ri, skin, ii, dst, count);
    return scan_large(i, dst, count);
  };
  // A large grain's stencil can be wide: walked once to size the row, once to scan it.
  auto visit_large = [&](std::size_t i, RowBuffer& buf) {
    std::size_t r = large_.size();
    stencil(i, [&](std::uint32_t kb, std::uint32_t ke) { r += ke - kb; });
    std::uint32_t* dst = room_for(buf, r);
    const Vec<D> xi = p.x[i];
    const double ri = p.radius[i];
    const auto ii = static_cast<std::uint32_t>(i);
    std::size_t count = 0;
    stencil(i, [&](std::uint32_t kb, std::uint32_t ke) {
      count = scan_range<D>(ids, xs, cell_r_.data(), kb, ke, xi, ri, skin, ii, dst, count);
    });
    return scan_large(i, dst, count);
  };

  // One visit per particle (the stencil scan is the cost): its sorted row goes to the calling
  // thread's buffer, then the rows are copied into place. The list is the same whoever scanned
  // which rows, so the results do not depend on the scheduling.
  if (!rows_) rows_ = std::make_shared<RowBuffers>();
  for (auto& buf : rows_->local) buf.used = 0;  // keeps the capacity: no allocation once warm
  row_src_.resize(n);
  row_at_.resize(n);
  out.row.assign(n + 1, 0);
  exec.for_blocks(n, grain, site_count_pairs, [&](std::size_t b, std::size_t e) {
    RowBuffer& buf = rows_->local.local();
    for (std::size_t i = b; i < e; ++i) {
      const std::size_t at = buf.used;
      const std::size_t count = is_large_[i] ? visit_large(i, buf) : visit_small(i, buf);
      std::uint32_t* row = buf.ids.data() + at;
      std::sort(row, row + count);
      buf.used = at + count;
      row_src_[i] = &buf.ids;
      row_at_[i] = static_cast<std::uint32_t>(at);
      out.row[i + 1] = static_cast<std::uint32_t>(count);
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
