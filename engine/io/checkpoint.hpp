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
inline constexpr unsigned checkpoint_version = 1;

void write_checkpoint(const std::string& dir, Simulation& sim);
// Reads one checkpoint file; throws CheckpointError naming the file and what is wrong.
std::unique_ptr<Simulation> read_checkpoint(const std::string& path, const std::vector<std::string>& overrides);
// The newest valid checkpoint of a run directory, falling back to the older one.
std::unique_ptr<Simulation> load_newest_checkpoint(const std::string& dir, const std::vector<std::string>& overrides);
std::vector<std::string> list_checkpoints(const std::string& dir);  // newest first

}  // namespace grainflow::io
