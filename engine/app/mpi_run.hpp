// `mpirun -np R grainflow run CONFIG` (issue 19): one spatial domain per rank
// (engine/sim/domains.hpp) over MPI, TBB or OpenMP threads inside each. Built when Open MPI is
// found (GRAINFLOW_WITH_MPI); MPI is initialised only when the process was started by mpirun
// (OMPI_COMM_WORLD_SIZE or PMI_SIZE set), so a plain `grainflow run` never touches it.
#pragma once

#include "engine/app/run.hpp"

namespace grainflow {

class MpiSession {
 public:
  MpiSession();   // MPI_Init_thread (MPI_THREAD_SERIALIZED) when launched by mpirun
  ~MpiSession();  // MPI_Finalize
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  bool active() const { return active_; }
  int rank() const { return rank_; }
  int size() const { return size_; }

 private:
  bool active_ = false;
  int rank_ = 0, size_ = 1;
};

// The decomposed run: every rank reads the input (an input error is the same everywhere and
// printed by rank 0 only); rank 0 owns the run directory and writes the serial run's outputs
// from every grain gathered there at the output steps (trace.csv, VTK frames, strobe.csv,
// convection and strobe fields, checkpoints, final_state.csv, summary.json with the ranks and
// threads per rank), all but the energy budget; an I/O error there, or a run-time guard on any
// rank, stops every rank with one message. Returns the exit code (the serial run's codes).
int run_decomposed(const RunRequest& req, const MpiSession& mpi);

}  // namespace grainflow
