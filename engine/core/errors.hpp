// Error types thrown at the edges (config, files, run-time guards). The command line turns
// each into one line on stderr and the exit code below; the hot loop never throws.
#pragma once

#include <stdexcept>
#include <string>

namespace grainflow {

enum ExitCode : int {
  exit_ok = 0,
  exit_input = 2,        // bad config, bad particle file, bad command line
  exit_runtime = 3,      // NaN state, escaped grain, excessive overlap
  exit_io = 4,           // output directory not writable, disk full
  exit_checkpoint = 5,   // no valid checkpoint to resume from
  exit_interrupted = 6,  // stopped by SIGINT/SIGTERM after writing a checkpoint
};

struct Error : std::runtime_error {
  int code;
  Error(int exit_code, const std::string& what) : std::runtime_error(what), code(exit_code) {}
};

struct InputError : Error {
  explicit InputError(const std::string& what) : Error(exit_input, what) {}
};
struct RuntimeGuardError : Error {
  explicit RuntimeGuardError(const std::string& what) : Error(exit_runtime, what) {}
};
struct IoError : Error {
  explicit IoError(const std::string& what) : Error(exit_io, what) {}
};
struct CheckpointError : Error {
  explicit CheckpointError(const std::string& what) : Error(exit_checkpoint, what) {}
};

}  // namespace grainflow
