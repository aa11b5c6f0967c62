// Reads the configuration from TOML into the engine's option structs (engine/sim/options.hpp),
// every key validated (unknown keys are errors) and `section.key=value` overrides applied
// first; errors name the key and value. And writes a Config back as complete TOML.
#pragma once

#include <string>
#include <vector>

#include "engine/sim/options.hpp"

namespace grainflow {

// Parse TOML text (source names it in errors) with overrides "section.key=value" applied.
// origins[k] is what the user typed for overrides[k] ("--threads 2"; default "--set ITEM"):
// an error in an overridden value names it instead of the file.
Config parse_config(const std::string& text, const std::string& source, const std::vector<std::string>& overrides = {},
                    const std::vector<std::string>& origins = {});
// Reads a regular file of at most 16 MiB (a directory, a device or an empty file is an error).
Config load_config(const std::string& path, const std::vector<std::string>& overrides = {},
                   const std::vector<std::string>& origins = {});

// The configuration of an empty file, with the defaults resolved (the integrator's dt fraction).
// (particles.count stays 0: a run needs a count or a file.)
Config default_config();

// Every key of every section with its value (defaults filled in), as TOML that parse_config
// reads back to the same Config. `grainflow config` prints it.
std::string config_to_toml(const Config& c);

}  // namespace grainflow
