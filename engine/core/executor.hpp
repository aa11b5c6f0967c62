// Backends decide only how an index range is split and scheduled; every stage hands them the
// same kernel. Serial runs blocks in order, TBB uses parallel_for with a chosen partitioner
// inside its own task_arena, OpenMP uses `omp parallel for schedule(runtime)` over blocks.
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <utility>

#include "engine/core/function_ref.hpp"

namespace grainflow {

enum class BackendKind { serial, tbb, openmp };

// The backend's own options (the [parallel] keys that concern scheduling only).
struct ExecutorOptions {
  BackendKind backend = BackendKind::serial;
  int threads = 1;
  std::string schedule = "static";   // OpenMP: static | dynamic | guided
  int chunk = 0;                     // OpenMP chunk in blocks (0: default)
  std::string partitioner = "auto";  // TBB: auto | simple | static | affinity
};

// Registry of backends: the name a user types and the kind.
inline constexpr std::array<std::pair<const char*, BackendKind>, 3> backend_names{
    {{"serial", BackendKind::serial}, {"tbb", BackendKind::tbb}, {"openmp", BackendKind::openmp}}};
inline constexpr std::array<const char*, 3> schedule_names{"static", "dynamic", "guided"};
inline constexpr std::array<const char*, 4> partitioner_names{"auto", "simple", "static", "affinity"};
const char* to_string(BackendKind);

// Loop sites: one per parallel loop of the step, so the TBB affinity partitioner can keep
// per-loop state.
enum LoopSite : int {
  site_predict,
  site_walls,
  site_displacement,
  site_bounds,
  site_cells,
  site_count_pairs,
  site_fill_pairs,
  site_merge,
  site_adjacency,
  site_detect,
  site_forces,
  site_tiles,
  site_correct,
  site_reduce,
  site_other,
  site_total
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
  // The calling thread's index in [0, threads()) while it runs a body (0 outside a loop), for
  // per-thread partial results.
  virtual int thread_index() const { return 0; }
};

std::unique_ptr<Executor> make_executor(const ExecutorOptions& options);

// One step of a spin wait: the CPU's pause hint (x86), nothing elsewhere. Shared by the OpenMP
// team's hand-off and the tiles' waits for a part (engine/sim/simulation.cpp).
inline void cpu_pause() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

}  // namespace grainflow
