// Drives a run: validates input before touching the output directory, steps the simulation,
// writes trace.csv rows, VTK frames (off the step loop) and checkpoints, and at the end
// final_state.csv and summary.json.
#pragma once

#include <cstdint>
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

}  // namespace grainflow
