// Plain-text outputs: trace.csv rows (each appended with one write, so a killed run leaves
// only complete rows), final_state.csv and summary.json (written to a temporary name, then
// renamed).
#pragma once

#include <string>

#include "engine/sim/simulation.hpp"

namespace grainflow::io {

// A CSV of rows that each start with a step number, appended with one write per row.
class RowFile {
 public:
  // append: keep existing rows (resume), dropping any after `after_step` and any partial line.
  // run_id (optional) is written as the first line, "# grainflow run_id ID".
  RowFile(const std::string& path, const char* header, bool append, long after_step, const std::string& run_id);
  ~RowFile();
  RowFile(const RowFile&) = delete;
  RowFile& operator=(const RowFile&) = delete;
  void sync();

 protected:
  void append_row(const char* text, std::size_t len);
  int fd_ = -1;
  std::string path_;
};

class TraceWriter : public RowFile {
 public:
  // dimension 3: the 3D columns (intruder_z; six walls, force and torque as 3 components).
  TraceWriter(const std::string& path, bool append, long after_step, const std::string& run_id = "", int dimension = 2);
  void write(const Observables& o);

 private:
  int dimension_;
};

// strobe.csv: one row per shaking cycle at observe.strobe_phase (see StrobeRow).
class StrobeWriter : public RowFile {
 public:
  StrobeWriter(const std::string& path, bool append, long after_step, const std::string& run_id = "");
  void write(const StrobeRow& r);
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
