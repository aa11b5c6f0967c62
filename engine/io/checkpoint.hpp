// Exact checkpoints: a versioned binary file (header, payload, FNV-1a checksum) holding all
// state a run needs to continue bit for bit, written atomically (engine/core/atomic_file.hpp),
// keeping the newest two.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "engine/io/config.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow::io {

inline constexpr char checkpoint_magic[8] = {'G', 'F', 'C', 'K', 'P', 'T', '0', '1'};
// Version 2 adds the run id (16 hex digits) and the dimension to the header; version 1 files (2D,
// no run id) still read.
inline constexpr unsigned checkpoint_version = 7;
inline constexpr std::size_t run_id_length = 16;

// Writes DIR/checkpoint-<step>.gfc and keeps the newest two checkpoints of this run (run_id);
// other files, and checkpoints of other runs, are never removed.
template <int D>
void write_checkpoint(const std::string& dir, SimulationT<D>& sim, const std::string& run_id = "");
// Reads one checkpoint file; throws CheckpointError naming the file and what is wrong, and
// InputError for an override that may not change on resume (resume_keys) or is invalid.
// run_id (optional) receives the file's run id ("" for a version-1 file).
std::unique_ptr<Simulation> read_checkpoint(const std::string& path, const std::vector<std::string>& overrides,
                                            std::string* run_id = nullptr,
                                            const std::vector<std::string>& origins = {});
// The same for D dimensions (a checkpoint records its dimension; another one is refused).
template <int D>
std::unique_ptr<SimulationT<D>> read_checkpoint_d(const std::string& path, const std::vector<std::string>& overrides,
                                                  std::string* run_id = nullptr,
                                                  const std::vector<std::string>& origins = {});
// The newest valid checkpoint of a run directory, falling back to the older one.
std::unique_ptr<Simulation> load_newest_checkpoint(const std::string& dir, const std::vector<std::string>& overrides);
// The checkpoints of DIR (checkpoint-<12 digits>.gfc only), newest first.
std::vector<std::string> list_checkpoints(const std::string& dir);
// The run id in a checkpoint's header ("" for version 1, or when the file is not a checkpoint).
std::string checkpoint_run_id(const std::string& path);
// The dimension recorded in a checkpoint's header (2 for version 1), 0 when the file is not
// a checkpoint (the reader then says what is wrong).
int checkpoint_dimension(const std::string& path);
// The keys that may change on resume: step count, output cadences, and the parallel settings
// that give bit-identical results.
bool resume_may_change(const std::string& key);

}  // namespace grainflow::io
