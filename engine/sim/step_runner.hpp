// Runs the stages of one timestep from the stage table (stages.hpp): in order (serial and
// OpenMP backends) or as a oneTBB flow graph built once per simulation from the table's edges
// (TBB backend), where wall motion and wall forces form a branch that runs alongside the
// neighbour / detect / pair-force chain.
#pragma once

#include <functional>
#include <memory>

#include "engine/core/executor.hpp"
#include "engine/sim/stages.hpp"

namespace grainflow {

class StepRunner {
 public:
  virtual ~StepRunner() = default;
  virtual void run_step() = 0;
};

// run_stage(s) runs one stage (called from the backend's threads, one stage at a time per
// stage; stages without an edge between them may run concurrently).
std::unique_ptr<StepRunner> make_step_runner(std::function<void(Stage)> run_stage, Executor& exec);

}  // namespace grainflow
