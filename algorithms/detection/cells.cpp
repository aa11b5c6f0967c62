// Linked-cell candidate search ("Verlet cells"). Grains are binned either by a counting sort
// or from a parallel loop into one tbb::concurrent_vector per cell (no lock, no barrier),
// each cell then sorted by id so the candidate order never depends on scheduling.
#include <algorithm>
#include <cmath>

#include <oneapi/tbb/concurrent_vector.h>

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

struct CellGrid::ConcurrentCells {
  std::vector<tbb::concurrent_vector<std::uint32_t>> cells;
};

CellGrid::CellGrid(const Particles<2>& p) {
  const std::size_t n = p.size();
  std::vector<double> r(p.radius.begin(), p.radius.end());
  double median = 0.0;
  if (n) {
    std::nth_element(r.begin(), r.begin() + static_cast<long>(n / 2), r.end());
    median = r[n / 2];
  }
  is_large_.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (p.radius[i] > 2.0 * median) {
      is_large_[i] = 1;
      large_.push_back(static_cast<std::uint32_t>(i));
    } else {
      r_small_max_ = std::max(r_small_max_, p.radius[i]);
    }
  }
  cell_of_.assign(n, 0);
}

void CellGrid::bin(const Particles<2>& p, CellInsertion insertion, Executor& exec, std::size_t grain) {
  const std::size_t n = p.size();
  const std::size_t ncell = cell_count();
  exec.for_blocks(n, grain, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      if (is_large_[i]) continue;
      const int cx = clamp_cell((p.x[i].x() - x0_) / h_, nx_);
      const int cy = clamp_cell((p.x[i].y() - y0_) / h_, ny_);
      cell_of_[i] = static_cast<std::uint32_t>(cy) * static_cast<std::uint32_t>(nx_) + static_cast<std::uint32_t>(cx);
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
  exec.for_blocks(ncell, 4096, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) cc[c].clear();
  });
  exec.for_blocks(n, grain, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i)
      if (!is_large_[i]) cc[cell_of_[i]].push_back(static_cast<std::uint32_t>(i));
  });
  exec.for_blocks(ncell, 256, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) {
      std::sort(cc[c].begin(), cc[c].end());
      cell_start_[c + 1] = static_cast<std::uint32_t>(cc[c].size());
    }
  });
  for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.resize(cell_start_[ncell]);
  exec.for_blocks(ncell, 256, site_cells, [&](std::size_t b, std::size_t e) {
    for (std::size_t c = b; c < e; ++c) std::copy(cc[c].begin(), cc[c].end(), cell_items_.begin() + cell_start_[c]);
  });
}

void CellGrid::build_pairs(const Particles<2>& p, double skin, CellInsertion insertion, Executor& exec,
                           std::size_t grain, PairList& out) {
  const std::size_t n = p.size();
  // Grid over the small grains' bounding box, cell edge = largest small diameter + skin.
  double xmin = 1e300, ymin = 1e300, xmax = -1e300, ymax = -1e300;
  std::size_t n_small = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (is_large_[i] || !std::isfinite(p.x[i].x()) || !std::isfinite(p.x[i].y())) continue;
    ++n_small;
    xmin = std::min(xmin, p.x[i].x());
    xmax = std::max(xmax, p.x[i].x());
    ymin = std::min(ymin, p.x[i].y());
    ymax = std::max(ymax, p.x[i].y());
  }
  if (n_small == 0) xmin = ymin = xmax = ymax = 0.0;
  h_ = 2.0 * r_small_max_ + skin;
  if (!(h_ > 0)) h_ = 1.0;
  // A sparse gas must not make millions of empty cells: at most ~4 cells per grain.
  const double area = (xmax - xmin + h_) * (ymax - ymin + h_);
  const double max_cells = 4.0 * static_cast<double>(n_small) + 64.0;
  if (area / (h_ * h_) > max_cells) h_ = std::sqrt(area / max_cells);
  // And no axis longer than 2^20 cells (a grain flung far away in an open box), so the counts
  // stay far inside int.
  constexpr double max_axis = 1 << 20;
  h_ = std::max({h_, (xmax - xmin) / (max_axis - 1), (ymax - ymin) / (max_axis - 1)});
  x0_ = xmin;
  y0_ = ymin;
  nx_ = static_cast<int>(std::min(std::floor((xmax - xmin) / h_) + 1, max_axis));
  ny_ = static_cast<int>(std::min(std::floor((ymax - ymin) / h_) + 1, max_axis));
  if (!(nx_ >= 1 && ny_ >= 1)) nx_ = ny_ = 1;
  bin(p, insertion, exec, grain);

  // Visits candidates j > i of row i, in no particular order.
  auto visit = [&](std::size_t i, auto&& emit) {
    const Vec<2> xi = p.x[i];
    const double ri = p.radius[i];
    int cx0, cx1, cy0, cy1;
    if (!is_large_[i]) {
      const int c = static_cast<int>(cell_of_[i]);
      const int cx = c % nx_, cy = c / nx_;
      cx0 = cx - 1; cx1 = cx + 1; cy0 = cy - 1; cy1 = cy + 1;
    } else {
      const double reach = ri + r_small_max_ + skin;
      cx0 = clamp_index((xi.x() - reach - x0_) / h_, nx_);
      cx1 = clamp_index((xi.x() + reach - x0_) / h_, nx_);
      cy0 = clamp_index((xi.y() - reach - y0_) / h_, ny_);
      cy1 = clamp_index((xi.y() + reach - y0_) / h_, ny_);
    }
    cx0 = std::max(cx0, 0); cy0 = std::max(cy0, 0);
    cx1 = std::min(cx1, nx_ - 1); cy1 = std::min(cy1, ny_ - 1);
    for (int cy = cy0; cy <= cy1; ++cy)
      for (int cx = cx0; cx <= cx1; ++cx) {
        const std::size_t c = static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(cx);
        for (std::uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
          const std::uint32_t j = cell_items_[k];
          if (j > i && within_reach(xi - p.x[j], ri + p.radius[j] + skin)) emit(j);
        }
      }
    for (const std::uint32_t j : large_)
      if (j > i && within_reach(xi - p.x[j], ri + p.radius[j] + skin)) emit(j);
  };

  out.row.assign(n + 1, 0);
  exec.for_blocks(n, grain, site_count_pairs, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t count = 0;
      visit(i, [&](std::uint32_t) { ++count; });
      out.row[i + 1] = count;
    }
  });
  for (std::size_t i = 0; i < n; ++i) out.row[i + 1] += out.row[i];
  out.partner.resize(out.row[n]);
  exec.for_blocks(n, grain, site_fill_pairs, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t at = out.row[i];
      visit(i, [&](std::uint32_t j) { out.partner[at++] = j; });
      std::sort(out.partner.begin() + out.row[i], out.partner.begin() + out.row[i + 1]);
    }
  });
}

}  // namespace grainflow
