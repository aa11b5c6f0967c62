// Backends decide only how an index range is split and scheduled; every stage hands them the
// same kernel. Serial runs blocks in order, TBB uses parallel_for with a chosen partitioner
// inside its own task_arena, OpenMP uses `omp parallel for schedule(runtime)` over blocks.
#pragma once

#include <cstddef>
#include <memory>

#include "engine/config.hpp"
#include "engine/function_ref.hpp"

namespace grainflow {

// Loop sites: one per parallel loop of the step, so the TBB affinity partitioner can keep
// per-loop state.
enum LoopSite : int {
  site_predict, site_walls, site_displacement, site_bounds, site_cells, site_count_pairs, site_fill_pairs,
  site_merge, site_adjacency, site_detect, site_forces, site_wall_forces, site_correct,
  site_reduce, site_other, site_total
};

class Executor {
 public:
  using Body = FunctionRef<void(std::size_t, std::size_t)>;
  virtual ~Executor() = default;
  // Calls body(begin, end) on blocks covering [0, n); blocks may run concurrently.
  virtual void for_blocks(std::size_t n, std::size_t grain, LoopSite site, Body body) = 0;
  // Runs f in the backend's thread context (the TBB arena); serial/OpenMP just call it.
  virtual void execute(FunctionRef<void()> f) { f(); }
  virtual BackendKind kind() const = 0;
  virtual int threads() const = 0;
};

std::unique_ptr<Executor> make_executor(const ParallelConfig& cfg);

}  // namespace grainflow
