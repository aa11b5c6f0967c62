// Drives a run: validates input before touching the output directory, steps the simulation,
// writes trace.csv rows, VTK frames (off the step loop) and checkpoints, and at the end
// final_state.csv and summary.json.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "engine/core/version.hpp"
#include "engine/io/config.hpp"

namespace grainflow {

struct RunRequest {
  Config config;
  std::string out_dir;
  bool quiet = false;
  bool resume = false;                 // continue from the newest valid checkpoint in out_dir
  long extra_steps = -1;               // with resume: run this many more steps (-1: up to the configured count)
  std::vector<std::string> overrides;  // with resume: section.key=value applied to the stored config
  std::vector<std::string> origins;    // what the user typed for each override (messages)
  bool overwrite = false;              // run: replace another run's files in out_dir
  std::uint64_t max_memory = 0;        // refuse a run estimated above this (0: the available memory)
};

// Returns the process exit code; input and I/O errors are thrown as grainflow::Error.
int run(const RunRequest& req);

class RunDirectory;
template <int D>
class SimulationT;

// What a run writes besides stepping, for a simulation stepped by its owner: `run` drives one
// for the command line, the Python module one for a steered Simulation (Simulation.output).
// The constructor does what `grainflow run` does before its first step: locks req.out_dir
// (another run's files there need req.overwrite), writes config.toml, opens trace.csv (and
// strobe.csv, VTK series) and records the current state as their first row and frame.
// after_step() after every step: run-time guards, observers, trace rows, frames, checkpoints,
// stop signals, progress (with a target); exit_ok, or exit_runtime / exit_interrupted with
// failure(). finish(code) writes the last frame, the end (or failure) checkpoint,
// final_state.csv and summary.json, and throws for a failed or interrupted run as `run` does.
// A session destroyed without finish() leaves a run that `grainflow resume` can continue from
// its last checkpoint.
class RunSession {
 public:
  template <int D>
  RunSession(const RunRequest& req, SimulationT<D>& sim, long target = -1);
  template <int D>
  RunSession(const RunRequest& req, SimulationT<D>& sim, long target, std::unique_ptr<RunDirectory> rd,
             std::string run_id, std::string resumed_from);
  ~RunSession();
  RunSession(const RunSession&) = delete;
  RunSession& operator=(const RunSession&) = delete;
  int after_step();
  // Whether after_step() after step `step` reads the simulation's state (an output is due, the
  // run ends, a stop signal is pending); when not, that step may run fused: sim.step(true).
  bool reads_state_after(long step) const;
  int finish(int exit_code);
  const std::string& run_id() const;
  const std::string& failure() const;

  // The session of D dimensions behind this interface (run.cpp).
  struct Impl {
    virtual ~Impl() = default;
    virtual int after_step() = 0;
    virtual bool reads_state_after(long step) const = 0;
    virtual int finish(int exit_code) = 0;
    std::string run_id, failure;
  };

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace grainflow
