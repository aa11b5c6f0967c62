// Runs the stages of one timestep: in order (serial and OpenMP backends) or as a oneTBB flow
// graph built once per simulation (TBB backend), where wall motion and wall forces form a
// branch that runs alongside the neighbour / detect / pair-force chain.
#pragma once

#include <memory>

namespace grainflow {

class Simulation;
class Executor;

class StepRunner {
 public:
  virtual ~StepRunner() = default;
  virtual void run_step() = 0;
};

std::unique_ptr<StepRunner> make_step_runner(Simulation& sim, Executor& exec);

}  // namespace grainflow
