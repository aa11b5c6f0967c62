// The command line as data: parse_command_line turns argv into a Command (or throws InputError
// naming what the user typed), so the fuzzer can drive it without running anything.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace grainflow {

struct Command {
  std::string command;                 // run | resume | config | version | help
  std::string target;                  // CONFIG.toml (run, config) or DIR (resume)
  std::string out;                     // --out
  std::vector<std::string> overrides;  // section.key=value, in the order given
  std::vector<std::string> origins;    // what the user typed for each override ("--threads 2")
  long steps = -1;                     // --steps
  bool quiet = false;
  bool overwrite = false;        // --overwrite: replace another run's files in --out
  bool defaults = false;         // config --defaults
  std::uint64_t max_memory = 0;  // --max-memory in bytes (0: the machine's available memory)
  std::string help;              // command "help": the text to print
};

Command parse_command_line(const std::vector<std::string>& args);  // args without argv[0]

extern const char* const usage_text;  // grainflow --help

}  // namespace grainflow
