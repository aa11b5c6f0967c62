// Plain-text outputs: trace.csv rows (each appended with one write, so a killed run leaves
// only complete rows), final_state.csv and summary.json (written to a temporary name, then
// renamed).
#pragma once

#include <string>

#include "engine/sim/simulation.hpp"

namespace grainflow::io {

class TraceWriter {
 public:
  // append: keep existing rows (resume), dropping any after `after_step` and any partial line.
  // run_id (optional) is written as the first line, "# grainflow run_id ID".
  TraceWriter(const std::string& path, bool append, long after_step, const std::string& run_id = "");
  ~TraceWriter();
  void write(const Observables& o);
  void sync();

 private:
  int fd_ = -1;
  std::string path_;
};

template <int D>
void write_final_state(const std::string& path, const SimulationT<D>& sim);

struct RunTiming {
  double wall_seconds = 0.0;
  long steps_run = 0;
  std::string status = "ok";
  std::string run_id;
};
template <int D>
void write_summary(const std::string& path, SimulationT<D>& sim, const RunTiming& timing);

std::string hex64(unsigned long long v);

}  // namespace grainflow::io
