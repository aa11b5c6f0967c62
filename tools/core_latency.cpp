// The machine's core-to-core round trip: two threads, pinned to CPUs 0 and 1, hand one cache
// line back and forth; prints the median of 7 batches of 20000 round trips in nanoseconds.
// The 2-thread benchmarks quote it (tools/bench_shaken.py, tools/bench.py shaken): on this shared
// VM the same binary's 2-thread shaken sample ran 0.34 s and, half an hour later, 0.45-0.51 s,
// while its serial run and two independent serial runs side by side kept their times. That is
// where the host put the two vCPUs, which a step handing data between its threads every ~40 us
// feels and independent processes do not (docs/performance.md, session 12).
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

namespace {

bool pin(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

}  // namespace

int main() {
  if (std::thread::hardware_concurrency() < 2) {
    std::fprintf(stderr, "core_latency: one CPU only\n");
    return 2;
  }
  constexpr int batches = 7, trips = 20000;
  alignas(64) std::atomic<long> flag{0};
  std::thread other([&] {
    pin(1);
    for (long i = 0; i < static_cast<long>(batches) * trips; ++i) {
      while (flag.load(std::memory_order_acquire) != 2 * i + 1) {
      }
      flag.store(2 * i + 2, std::memory_order_release);
    }
  });
  pin(0);
  std::vector<double> ns;
  long i = 0;
  for (int b = 0; b < batches; ++b) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < trips; ++k, ++i) {
      flag.store(2 * i + 1, std::memory_order_release);
      while (flag.load(std::memory_order_acquire) != 2 * i + 2) {
      }
    }
    ns.push_back(std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / trips);
  }
  other.join();
  std::sort(ns.begin(), ns.end());
  std::printf("%.0f\n", ns[batches / 2]);
  return 0;
}
