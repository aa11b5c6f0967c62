// All-pairs candidate search: two passes over the upper triangle (count, then fill), so each
// row is written by one task and comes out ascending without sorting.
#include "algorithms/detection/detection.hpp"

namespace grainflow {

// Rows shrink with i; blocks of at most this many rows keep the triangle balanced.
constexpr std::size_t all_pairs_block = 16;

template <int D>
void build_all_pairs(const Particles<D>& p, double skin, Executor& exec, std::size_t grain, PairListT<D>& out) {
  const std::size_t n = p.size();
  out.row.assign(n + 1, 0);
  const std::size_t g = grain > all_pairs_block ? all_pairs_block : grain;
  exec.for_blocks(n, g, site_count_pairs, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t c = 0;
      for (std::size_t j = i + 1; j < n; ++j)
        if (within_reach<D>(p.x[i] - p.x[j], p.radius[i] + p.radius[j] + skin)) ++c;
      out.row[i + 1] = c;
    }
  });
  for (std::size_t i = 0; i < n; ++i) out.row[i + 1] += out.row[i];
  out.partner.resize(out.row[n]);
  exec.for_blocks(n, g, site_fill_pairs, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t at = out.row[i];
      for (std::size_t j = i + 1; j < n; ++j)
        if (within_reach<D>(p.x[i] - p.x[j], p.radius[i] + p.radius[j] + skin))
          out.partner[at++] = static_cast<std::uint32_t>(j);
    }
  });
}

template void build_all_pairs(const Particles<2>&, double, Executor&, std::size_t, PairListT<2>&);
template void build_all_pairs(const Particles<3>&, double, Executor&, std::size_t, PairListT<3>&);

}  // namespace grainflow
