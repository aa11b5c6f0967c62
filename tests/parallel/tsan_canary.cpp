// ThreadSanitizer canary: proves that the happens-before annotations of the TBB backend
// (engine/tsan_annotations.hpp) and tests/tsan.supp do not hide a real race. Two blocks of one
// for_blocks loop, run by different threads, increment a plain int ("race": TSan must report
// it) or a std::atomic ("atomic": it must stay silent). Built and run under the tsan preset only.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

#include "engine/core/executor.hpp"

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "race";
  grainflow::ExecutorOptions cfg;
  cfg.backend = grainflow::BackendKind::tbb;
  cfg.threads = 2;
  auto exec = grainflow::make_executor(cfg);
  int plain = 0;
  std::atomic<int> atomic{0};
  std::atomic<int> threads_seen{0};
  exec->execute([&] {
    exec->for_blocks(64, 1, grainflow::site_other, [&](std::size_t, std::size_t) {
      thread_local bool counted = false;
      if (!counted) {
        counted = true;
        threads_seen.fetch_add(1);
      }
      // Long enough per block that the second thread takes blocks too.
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (mode == "race")
        ++plain;
      else
        atomic.fetch_add(1, std::memory_order_relaxed);
    });
  });
  std::printf("tsan_canary %s: %d threads ran blocks, plain=%d atomic=%d\n", mode.c_str(), threads_seen.load(), plain,
              atomic.load());
  return threads_seen.load() >= 2 ? 0 : 1;
}
