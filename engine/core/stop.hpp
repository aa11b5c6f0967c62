// The process-wide stop request of a run (SIGINT, SIGTERM, SIGHUP, SIGPIPE; installed by the run
// loop, engine/app/run.cpp), readable from every layer so that long set-up loops (the particle
// generator, the start-up checks) can stop early too.
#pragma once

#include <csignal>

namespace grainflow {

inline volatile std::sig_atomic_t& stop_signal_flag() {
  static volatile std::sig_atomic_t flag = 0;
  return flag;
}
// The signal that asked to stop, or 0.
inline int stop_requested() { return stop_signal_flag(); }

}  // namespace grainflow
