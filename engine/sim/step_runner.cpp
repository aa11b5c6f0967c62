// The serial/OpenMP stage sequence and the TBB flow graph of one timestep, both read from
// stage_table (stages.hpp).
#include "engine/sim/step_runner.hpp"

#include <oneapi/tbb/flow_graph.h>

#include <vector>

#include "engine/core/tsan_annotations.hpp"

namespace grainflow {
namespace {

// ThreadSanitizer sync address of the graph's edges (a global: acquiring it reads no node state).
char tsan_graph = 0;

// The stages in table order, inside one execute() (OpenMP: one parallel region per step).
class SequentialRunner final : public StepRunner {
 public:
  SequentialRunner(std::function<void(Stage)> f, Executor& exec) : run_(std::move(f)), exec_(exec) {}
  void run_step() override {
    exec_.execute([&] {
      for (const StageInfo& s : stage_table) run_(s.stage);
    });
  }

 private:
  std::function<void(Stage)> run_;
  Executor& exec_;
};

class FlowGraphRunner final : public StepRunner {
  // lightweight: a node whose predecessors are done runs in the thread that finished them
  // instead of being spawned as a new task. Every node's body is a parallel_for (or a few
  // microseconds of serial work), so spawning only added a hand-over; measured at 10^5 grains,
  // TBB x2: 2.2-2.4e7 particle-steps/s with spawned nodes, 3.2-3.3e7 lightweight.
  using Node = tbb::flow::continue_node<tbb::flow::continue_msg, tbb::flow::lightweight>;
  using Msg = tbb::flow::continue_msg;

 public:
  FlowGraphRunner(std::function<void(Stage)> f, Executor& exec) : run_(std::move(f)), exec_(exec) {
    exec_.execute([&] { build(); });
  }
  void run_step() override {
    exec_.execute([&] {
      hb_release(&tsan_graph);
      start_->try_put(Msg{});
      graph_->wait_for_all();
      hb_acquire(&tsan_graph);
    });
  }

 private:
  void build() {
    graph_ = std::make_unique<tbb::flow::graph>();
    start_ = std::make_unique<tbb::flow::broadcast_node<Msg>>(*graph_);
    for (const StageInfo& s : stage_table) {
      const Stage st = s.stage;
      nodes_.push_back(std::make_unique<Node>(*graph_, [this, st](const Msg&) {
        hb_acquire(&tsan_graph);  // after the predecessors (TBB orders them; TSan cannot see it)
        run_(st);
        hb_release(&tsan_graph);
      }));
    }
    for (const StageInfo& s : stage_table) {
      Node& node = *nodes_[static_cast<std::size_t>(s.stage)];
      if (s.after_count == 0) tbb::flow::make_edge(*start_, node);
      for (int a = 0; a < s.after_count; ++a)
        tbb::flow::make_edge(*nodes_[static_cast<std::size_t>(s.after[static_cast<std::size_t>(a)])], node);
    }
  }

  std::function<void(Stage)> run_;
  Executor& exec_;
  std::unique_ptr<tbb::flow::graph> graph_;
  std::unique_ptr<tbb::flow::broadcast_node<Msg>> start_;
  std::vector<std::unique_ptr<Node>> nodes_;
};

}  // namespace

std::unique_ptr<StepRunner> make_step_runner(std::function<void(Stage)> run_stage, Executor& exec) {
  if (exec.kind() == BackendKind::tbb) return std::make_unique<FlowGraphRunner>(std::move(run_stage), exec);
  return std::make_unique<SequentialRunner>(std::move(run_stage), exec);
}

}  // namespace grainflow
