// The three backends behind Executor.
#include "engine/core/executor.hpp"

#include "engine/core/tsan_annotations.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <limits>
#include <mutex>
#include <string>
#include <thread>

#include <omp.h>
#if defined(__linux__)
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>
#include <oneapi/tbb/task_arena.h>

namespace grainflow {
namespace {

// ThreadSanitizer sync addresses of parallel_for's fork and join (engine/tsan_annotations.hpp).
char tsan_fork = 0, tsan_join = 0;

// The blocks of a parallel backend, in order, on the calling thread: a fused pass (correct then
// the next predict, the orientation, the budget's copies) then works on one block while it is
// in cache, as it does on the threads of TBB and OpenMP. (One block of all n, as before,
// streamed the whole state through memory once per pass: the 3D 10^5-sphere bed ran 7-8 %
// slower so, 200 steps, 1 thread.) The bodies give the same bits whatever the blocks, as on
// TBB, whose blocks vary from run to run.
class SerialExecutor final : public Executor {
 public:
  void for_blocks(std::size_t n, std::size_t grain, LoopSite, Body body) override {
    const std::size_t g = grain ? grain : n;
    for (std::size_t b = 0; b < n; b += g) body(b, std::min(n, b + g));
  }
  BackendKind kind() const override { return BackendKind::serial; }
  int threads() const override { return 1; }
};

class TbbExecutor final : public Executor {
 public:
  // global_control lifts TBB's default worker limit (cores - 1) when more threads than cores
  // are asked for (the paper's over-subscribed points of Figures 3-4).
  TbbExecutor(int threads, const std::string& partitioner)
      : limit_(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads)),
        arena_(threads),
        threads_(threads) {
    if (partitioner == "simple")
      kind_ = Part::simple;
    else if (partitioner == "static")
      kind_ = Part::stat;
    else if (partitioner == "affinity")
      kind_ = Part::affinity;
    else
      kind_ = Part::automatic;
  }
  void for_blocks(std::size_t n, std::size_t grain, LoopSite site, Body body) override {
    if (n == 0) return;
    if (n <= grain) return body(0, n);
    const tbb::blocked_range<std::size_t> range(0, n, grain);
    hb_release(&tsan_fork);
    auto f = [&](const tbb::blocked_range<std::size_t>& r) {
      hb_acquire(&tsan_fork);  // a global: acquiring reads nothing that the fork published
      body(r.begin(), r.end());
      hb_release(&tsan_join);
    };
    switch (kind_) {
      case Part::simple:
        tbb::parallel_for(range, f, tbb::simple_partitioner());
        break;
      case Part::stat:
        tbb::parallel_for(range, f, tbb::static_partitioner());
        break;
      case Part::affinity:
        tbb::parallel_for(range, f, affinity_[step_site(site)]);
        break;
      default:
        tbb::parallel_for(range, f, tbb::auto_partitioner());
        break;
    }
    hb_acquire(&tsan_join);
  }
  void execute(FunctionRef<void()> f) override {
    arena_.execute([&] { f(); });
  }
  BackendKind kind() const override { return BackendKind::tbb; }
  int threads() const override { return threads_; }
  int thread_index() const override {
    const int t = tbb::this_task_arena::current_thread_index();
    return t >= 0 && t < threads_ ? t : 0;
  }

 private:
  enum class Part { automatic, simple, stat, affinity };
  // The per-particle loops of the step (predict, forces, correct) share one affinity state, so
  // the same particles stay on the same thread (and in its cache) from stage to stage.
  static LoopSite step_site(LoopSite s) {
    return s == site_predict || s == site_forces || s == site_correct || s == site_detect ? site_predict : s;
  }
  tbb::global_control limit_;
  tbb::task_arena arena_;
  int threads_;
  Part kind_ = Part::automatic;
  std::array<tbb::affinity_partitioner, site_total> affinity_;
};

// OpenMP: a loop outside execute() is its own `omp parallel for`. Inside execute() (a whole
// step, a rebuild) one team lives for all of f: the calling thread runs f, and each for_blocks
// it calls hands the loop to the team (one parallel region per step instead of one per loop;
// the blocks and their order are the same, so are the bits). The hand-off is one counter the
// team waits on and one it counts its finished threads on, instead of a barrier before and after
// each loop: two barriers per loop cost the 2-thread shaken sample ~8 % against TBB's one fork
// and join (docs/performance.md, session 12).
class OpenMpExecutor final : public Executor {
 public:
  OpenMpExecutor(int threads, const std::string& schedule, int chunk)
      : threads_(threads),
        spin_limit_(passive_wait() || static_cast<unsigned>(threads) > std::max(1u, std::thread::hardware_concurrency())
                        ? 64
                        : 100000) {
    omp_sched_t kind = omp_sched_static;
    if (schedule == "dynamic")
      kind = omp_sched_dynamic;
    else if (schedule == "guided")
      kind = omp_sched_guided;
    omp_set_schedule(kind, chunk);
  }
  void for_blocks(std::size_t n, std::size_t grain, LoopSite, Body body) override {
    if (n == 0) return;
    if (n <= grain) return body(0, n);
    const long blocks = static_cast<long>((n + grain - 1) / grain);
    if (in_body_) {  // a loop inside a loop's body: its blocks in order, on this thread
      for (long b = 0; b < blocks; ++b) run_block(n, grain, b, body);
      return;
    }
    if (team_) {
      job_ = {n, grain, blocks, &body};
      const int job = posted_.load(std::memory_order_relaxed) + 1;
      post(posted_, job);
      share();
      wait_until(finished_, job * team_size_);
      return;
    }
#pragma omp parallel for schedule(runtime) num_threads(threads_)
    for (long b = 0; b < blocks; ++b) run_block(n, grain, b, body);
  }
  void execute(FunctionRef<void()> f) override {
    if (team_ || in_body_ || threads_ <= 1) return f();
    std::exception_ptr error;
#pragma omp parallel num_threads(threads_)
    {
      if (omp_get_thread_num() == 0) {
        team_size_ = omp_get_num_threads();  // (the runtime may give fewer than asked)
        team_ = true;
        try {
          f();
        } catch (...) {
          error = std::current_exception();
        }
        team_ = false;
        job_ = {};  // no blocks: the team's end
        post(posted_, posted_.load(std::memory_order_relaxed) + 1);
      } else {
        for (int seen = 0;; ++seen) {  // (posted_ is 0 when the region starts)
          wait_until(posted_, seen + 1);
          if (job_.blocks == 0) break;
          share();
        }
      }
    }
    // (the region's end joined the team: every thread has seen the end)
    posted_.store(0, std::memory_order_relaxed);
    finished_.store(0, std::memory_order_relaxed);
    if (error) std::rethrow_exception(error);
  }
  BackendKind kind() const override { return BackendKind::openmp; }
  int threads() const override { return threads_; }
  int thread_index() const override { return omp_get_thread_num(); }

 private:
  struct Job {
    std::size_t n = 0, grain = 0;
    long blocks = 0;
    const Body* body = nullptr;
  };
  static void run_block(std::size_t n, std::size_t grain, long b, const Body& body) {
    const std::size_t begin = static_cast<std::size_t>(b) * grain;
    const std::size_t end = begin + grain < n ? begin + grain : n;
    body(begin, end);
  }
  // Every thread of the team: the posted loop's blocks, shared by the run's schedule, then one
  // count in finished_ (the thread that posted waits for all of them).
  void share() {
    const Job j = job_;
    in_body_ = true;
#pragma omp for schedule(runtime) nowait
    for (long b = 0; b < j.blocks; ++b) run_block(j.n, j.grain, b, *j.body);
    in_body_ = false;
    post(finished_, 0, true);
  }
  // OMP_WAIT_POLICY=passive: the user asked the team not to spin.
  static bool passive_wait() {
    const char* p = std::getenv("OMP_WAIT_POLICY");
    if (!p) return false;
    std::string v(p);
    for (char& c : v) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return v == "passive";
  }
  // Until c reaches at least v: spins (pause), then sleeps in the kernel (Linux: a futex on c;
  // elsewhere a condition variable). Not std::atomic::wait: GCC 12's lost a notification here
  // (a 2-thread run under OMP_WAIT_POLICY=passive hung, both threads asleep in it). As GOMP's
  // own barrier: a team with more threads than CPUs, or under OMP_WAIT_POLICY=passive, sleeps
  // almost at once (the thread it waits for may need this CPU), else it spins for ~1e5 pauses (a
  // rebuild's serial sections between two loops last ~20 us).
  //
  // A sleeper counts itself in sleepers_, then reads c; post writes c, then reads sleepers_ (all
  // seq_cst): one of the two sees the other's write, so either the thread does not sleep or post
  // wakes it (a futex wait returns at once when c is no longer the value it read).
  void wait_until(const std::atomic<int>& c, int v) {
    for (int spins = 0; spins < spin_limit_; ++spins) {
      if (c.load(std::memory_order_acquire) >= v) return;
      cpu_pause();
    }
#if defined(__linux__)
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    for (int cur = c.load(std::memory_order_seq_cst); cur < v; cur = c.load(std::memory_order_seq_cst))
      syscall(SYS_futex, reinterpret_cast<const int*>(&c), FUTEX_WAIT_PRIVATE, cur, nullptr, nullptr, 0);
    sleepers_.fetch_sub(1, std::memory_order_seq_cst);
#else
    std::unique_lock<std::mutex> lock(sleep_mutex_);
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    while (c.load(std::memory_order_seq_cst) < v) sleep_cv_.wait(lock);
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
#endif
  }
  // c = v (or c += 1 with add), then a wake-up for the sleeping threads.
  void post(std::atomic<int>& c, int v, bool add = false) {
    if (add)
      c.fetch_add(1, std::memory_order_seq_cst);
    else
      c.store(v, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) == 0) return;
#if defined(__linux__)
    syscall(SYS_futex, reinterpret_cast<int*>(&c), FUTEX_WAKE_PRIVATE, std::numeric_limits<int>::max(), nullptr,
            nullptr, 0);
#else
    const std::lock_guard<std::mutex> lock(sleep_mutex_);
    sleep_cv_.notify_all();
#endif
  }
  int threads_;
  bool team_ = false;  // read by the thread that runs execute's f only
  Job job_;            // written by that thread before posting a loop, read by the team after
  // Loops posted to the team (release: job_ is written) and threads done with them (cumulative:
  // the n-th loop is done when finished_ reaches n x the team's size); zero outside execute().
  alignas(64) std::atomic<int> posted_{0};
  alignas(64) std::atomic<int> finished_{0};
  int spin_limit_;
  std::mutex sleep_mutex_;
  std::condition_variable sleep_cv_;
  std::atomic<int> sleepers_{0};
  int team_size_ = 1;  // the running team's threads (set by thread 0 before it posts a loop)
  static thread_local bool in_body_;
};
thread_local bool OpenMpExecutor::in_body_ = false;

}  // namespace

const char* to_string(BackendKind b) {
  for (const auto& [name, kind] : backend_names)
    if (kind == b) return name;
  return "?";
}

std::unique_ptr<Executor> make_executor(const ExecutorOptions& cfg) {
  switch (cfg.backend) {
    case BackendKind::tbb:
      return std::make_unique<TbbExecutor>(cfg.threads, cfg.partitioner);
    case BackendKind::openmp:
      return std::make_unique<OpenMpExecutor>(cfg.threads, cfg.schedule, cfg.chunk);
    default:
      return std::make_unique<SerialExecutor>();
  }
}

}  // namespace grainflow
