// The signals that stop a run with a checkpoint (Ctrl-C, kill, a closed terminal, a closed pipe
// on stderr: `grainflow run ... 2>&1 | head -1`), shared by the serial run (run.cpp) and the
// decomposed one (mpi_run.cpp). The handler only sets stop_signal_flag (engine/core/stop.hpp);
// the run loops read it between steps.
#pragma once

#include <csignal>
#include <iterator>

#include "engine/core/stop.hpp"

namespace grainflow {

extern "C" inline void grainflow_on_stop_signal(int sig) { stop_signal_flag() = sig; }

inline constexpr int stop_signals[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE};

inline const char* signal_name(int sig) {
  switch (sig) {
    case SIGINT:
      return "SIGINT";
    case SIGTERM:
      return "SIGTERM";
    case SIGHUP:
      return "SIGHUP";
    case SIGPIPE:
      return "SIGPIPE";
    default:
      return "a signal";
  }
}

// Installs the handler for stop_signals and restores the old handlers on destruction.
class StopSignals {
 public:
  StopSignals() {
    stop_signal_flag() = 0;
    for (std::size_t k = 0; k < std::size(stop_signals); ++k)
      old_[k] = std::signal(stop_signals[k], grainflow_on_stop_signal);
  }
  ~StopSignals() {
    for (std::size_t k = 0; k < std::size(stop_signals); ++k) std::signal(stop_signals[k], old_[k]);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  void (*old_[std::size(stop_signals)])(int);
};

}  // namespace grainflow
