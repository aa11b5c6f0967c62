// Serial/OpenMP stage sequence and the TBB flow graph of one timestep:
//
//   start -+- predict -- neighbours -- detect -- forces --+- correct
//          +- walls ------------------- wall_forces ------+
//             (wall_forces also waits for neighbours, which keeps its candidate list)
#include "engine/step_runner.hpp"

#include <oneapi/tbb/flow_graph.h>

#include "engine/executor.hpp"
#include "engine/simulation.hpp"
#include "engine/tsan_annotations.hpp"

namespace grainflow {
namespace {

// ThreadSanitizer sync address of the graph's edges (a global: acquiring it reads no node state).
char tsan_graph = 0;

class SequentialRunner final : public StepRunner {
 public:
  explicit SequentialRunner(Simulation& sim) : sim_(sim) {}
  void run_step() override {
    for (Stage s : {Stage::walls, Stage::predict, Stage::neighbours, Stage::detect, Stage::forces, Stage::wall_forces,
                    Stage::correct})
      sim_.run_stage(s);
  }

 private:
  Simulation& sim_;
};

class FlowGraphRunner final : public StepRunner {
  // lightweight: a node whose predecessors are done runs in the thread that finished them
  // instead of being spawned as a new task. Every node's body is a parallel_for (or a few
  // microseconds of serial work), so spawning only added a hand-over; measured at 10^5 grains,
  // TBB x2: 2.2-2.4e7 particle-steps/s with spawned nodes, 3.2-3.3e7 lightweight.
  using Node = tbb::flow::continue_node<tbb::flow::continue_msg, tbb::flow::lightweight>;
  using Msg = tbb::flow::continue_msg;

 public:
  FlowGraphRunner(Simulation& sim, Executor& exec) : sim_(sim), exec_(exec) {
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
  std::unique_ptr<Node> node(Stage s) {
    return std::make_unique<Node>(*graph_, [this, s](const Msg&) {
      hb_acquire(&tsan_graph);  // after the predecessors (TBB orders them; TSan cannot see it)
      sim_.run_stage(s);
      hb_release(&tsan_graph);
    });
  }
  void build() {
    graph_ = std::make_unique<tbb::flow::graph>();
    start_ = std::make_unique<tbb::flow::broadcast_node<Msg>>(*graph_);
    walls_ = node(Stage::walls);
    predict_ = node(Stage::predict);
    neighbours_ = node(Stage::neighbours);
    detect_ = node(Stage::detect);
    forces_ = node(Stage::forces);
    wall_forces_ = node(Stage::wall_forces);
    correct_ = node(Stage::correct);
    tbb::flow::make_edge(*start_, *predict_);
    tbb::flow::make_edge(*start_, *walls_);
    tbb::flow::make_edge(*predict_, *neighbours_);
    tbb::flow::make_edge(*neighbours_, *detect_);
    tbb::flow::make_edge(*detect_, *forces_);
    tbb::flow::make_edge(*neighbours_, *wall_forces_);
    tbb::flow::make_edge(*walls_, *wall_forces_);
    tbb::flow::make_edge(*forces_, *correct_);
    tbb::flow::make_edge(*wall_forces_, *correct_);
  }

  Simulation& sim_;
  Executor& exec_;
  std::unique_ptr<tbb::flow::graph> graph_;
  std::unique_ptr<tbb::flow::broadcast_node<Msg>> start_;
  std::unique_ptr<Node> walls_, predict_, neighbours_, detect_, forces_, wall_forces_, correct_;
};

}  // namespace

std::unique_ptr<StepRunner> make_step_runner(Simulation& sim, Executor& exec) {
  if (exec.kind() == BackendKind::tbb) return std::make_unique<FlowGraphRunner>(sim, exec);
  return std::make_unique<SequentialRunner>(sim);
}

}  // namespace grainflow
