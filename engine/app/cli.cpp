// The grainflow command line (see usage_text). Hand-written: nine options that are
// shorthands for config keys, three commands; every value is checked here or by the config
// reader, which names the option the user typed.
#include "engine/app/cli.hpp"

#include <cerrno>
#include <cstdlib>
#include <utility>

#include "engine/core/errors.hpp"

namespace grainflow {

const char* const usage_text =
    "usage: grainflow run CONFIG.toml [--out DIR] [--overwrite] [--set SECTION.KEY=VALUE]... [--steps N]\n"
    "                 [--backend serial|tbb|openmp] [--threads N] [--detector all-pairs|verlet-list|cells]\n"
    "                 [--integrator gear|verlet] [--schedule static|dynamic|guided] [--chunk N]\n"
    "                 [--partitioner auto|simple|static|affinity] [--force-mode pair-twice|slots]\n"
    "                 [--max-memory SIZE] [--quiet]\n"
    "       grainflow resume DIR [--steps N] [--set KEY=VALUE] [--backend B] [--threads N] [--quiet]\n"
    "       grainflow config CONFIG.toml [--set SECTION.KEY=VALUE]...   (the effective configuration as TOML)\n"
    "       grainflow config --defaults                                (every key with its default)\n"
    "       grainflow --version\n"
    "--out DIR belongs to one run: a directory holding another run's files is refused unless --overwrite.\n"
    "--max-memory SIZE (bytes, or with K, M, G): refuse a run whose estimated memory exceeds it (default: the\n"
    "machine's available memory). resume may change only steps, output cadences and parallel.* settings.\n";

namespace {

// A whole number, optionally negative, in long's range; false for anything else.
bool parse_long(const std::string& v, long& out) {
  if (v.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtol(v.c_str(), &end, 10);
  return *end == '\0' && errno == 0 && (v[0] == '-' || (v[0] >= '0' && v[0] <= '9'));
}

std::uint64_t parse_size(const std::string& opt, const std::string& v) {
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(v.c_str(), &end);
  double mult = 1.0;
  const std::string unit = end ? std::string(end) : "";
  if (unit == "K" || unit == "k" || unit == "KiB")
    mult = 1024.0;
  else if (unit == "M" || unit == "MiB")
    mult = 1024.0 * 1024.0;
  else if (unit == "G" || unit == "GiB")
    mult = 1024.0 * 1024.0 * 1024.0;
  else if (!unit.empty())
    throw InputError("option " + opt + ": bad value '" + v + "' (bytes, or a number with K, M or G)");
  if (v.empty() || errno != 0 || !(x > 0) || x * mult > 1.8e19)
    throw InputError("option " + opt + ": bad value '" + v + "' (a positive size: bytes, or a number with K, M or G)");
  return static_cast<std::uint64_t>(x * mult);
}

}  // namespace

Command parse_command_line(const std::vector<std::string>& args) {
  Command a;
  if (args.empty()) throw InputError("missing command (see grainflow --help)");
  a.command = args[0];
  if (a.command == "--version" || a.command == "version") {
    a.command = "version";
    return a;
  }
  if (a.command == "--help" || a.command == "-h" || a.command == "help") {
    a.command = "help";
    return a;
  }
  if (a.command != "run" && a.command != "resume" && a.command != "config")
    throw InputError("unknown command '" + a.command + "' (see grainflow --help)");
  // Options that are shorthands for a config key.
  static const std::pair<const char*, const char*> keyed[] = {{"--backend", "parallel.backend"},
                                                              {"--threads", "parallel.threads"},
                                                              {"--detector", "simulation.detector"},
                                                              {"--integrator", "simulation.integrator"},
                                                              {"--schedule", "parallel.schedule"},
                                                              {"--chunk", "parallel.chunk"},
                                                              {"--partitioner", "parallel.partitioner"},
                                                              {"--force-mode", "parallel.force_mode"},
                                                              {"--grain", "parallel.grain"}};
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& s = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw InputError("option " + s + " needs a value");
      return args[++i];
    };
    bool matched = false;
    for (auto& [opt, key] : keyed)
      if (s == opt) {
        const std::string v = value();
        long n = 0;
        // A number goes in as a TOML integer (so its range is checked as the key's), anything
        // else as a string (so a choice is checked against the key's names).
        const bool numeric = parse_long(v, n);
        std::string quoted;
        for (char ch : v) {
          if (ch == '"' || ch == '\\') quoted += '\\';
          quoted += ch;
        }
        a.overrides.push_back(std::string(key) + "=" + (numeric ? v : "\"" + quoted + "\""));
        a.origins.push_back(s + " " + v);
        matched = true;
      }
    if (matched) continue;
    if (s == "--out") {
      a.out = value();
      if (a.out.empty()) throw InputError("option --out: empty directory name");
    } else if (s == "--set") {
      const std::string v = value();
      a.overrides.push_back(v);
      a.origins.push_back("--set " + v);
    } else if (s == "--steps") {
      const std::string v = value();
      if (!parse_long(v, a.steps) || a.steps < 0)
        throw InputError("option --steps: bad value '" + v + "' (a whole number of steps in 0..9223372036854775807)");
    } else if (s == "--max-memory") {
      a.max_memory = parse_size(s, value());
    } else if (s == "--quiet") {
      a.quiet = true;
    } else if (s == "--overwrite") {
      a.overwrite = true;
    } else if (s == "--defaults" && a.command == "config") {
      a.defaults = true;
    } else if (!s.empty() && s[0] == '-') {
      throw InputError("unknown option '" + s + "' (see grainflow --help)");
    } else if (a.target.empty()) {
      a.target = s;
    } else {
      throw InputError("unexpected argument '" + s + "'");
    }
  }
  if (a.defaults && (!a.target.empty() || !a.overrides.empty()))
    throw InputError("config --defaults takes no CONFIG and no --set");
  if (a.command == "resume" && !a.out.empty())
    throw InputError("option --out " + a.out + ": resume continues the run in DIR itself (grainflow resume DIR)");
  if (a.command == "resume" && a.overwrite) throw InputError("option --overwrite: not with resume");
  if (a.target.empty() && !a.defaults)
    throw InputError(std::string("missing ") + (a.command == "resume" ? "DIR" : "CONFIG") + " (see grainflow --help)");
  return a;
}

}  // namespace grainflow
