// The grainflow command line, parsed with CLI11 (Debian libcli11-dev): subcommands run, resume
// and config, every option with its help text (`grainflow run --help`). Options that are
// shorthands for a config key become overrides, in the order given, each remembering what the
// user typed so that the config reader can name it in a message. Unknown options and commands
// get a "did you mean".
#include "engine/app/cli.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <map>
#include <utility>

#include "engine/core/errors.hpp"
#include "engine/core/suggest.hpp"
#include "engine/core/version.hpp"
#include "engine/sim/options.hpp"

namespace grainflow {

const char* const usage_text =
    "usage: grainflow run CONFIG.toml [--out DIR] [--overwrite] [--set SECTION.KEY=VALUE]... [--steps N] [options]\n"
    "       grainflow resume DIR [--steps N] [--set KEY=VALUE]... [--backend B] [--threads N] [--quiet]\n"
    "       grainflow config CONFIG.toml [--set SECTION.KEY=VALUE]...   (the effective configuration as TOML)\n"
    "       grainflow config --defaults                                (every key with its default)\n"
    "       grainflow --version | --help | COMMAND --help\n";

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

template <std::size_t N, class E>
std::string names_of(const std::array<std::pair<const char*, E>, N>& table) {
  std::string s;
  for (const auto& [name, e] : table) s += std::string(s.empty() ? "" : "|") + name;
  return s;
}
template <std::size_t N>
std::string names_of(const std::array<const char*, N>& table) {
  std::string s;
  for (const char* name : table) s += std::string(s.empty() ? "" : "|") + name;
  return s;
}
std::string integrator_names() {
  std::string s;
  for (const auto& i : integrators) s += std::string(s.empty() ? "" : "|") + i.name;
  return s;
}

struct Keyed {
  const char* option;
  const char* key;
  std::string help;
  bool on_resume;
};

std::vector<Keyed> keyed_options() {
  return {
      {"--backend", "parallel.backend", "backend: " + names_of(backend_names) + " (parallel.backend)", true},
      {"--threads", "parallel.threads", "worker threads, 1..1024 (parallel.threads)", true},
      {"--detector", "simulation.detector", "contact detector: " + names_of(detector_names) + " (simulation.detector)",
       false},
      {"--integrator", "simulation.integrator", "integrator: " + integrator_names() + " (simulation.integrator)",
       false},
      {"--schedule", "parallel.schedule", "OpenMP schedule: " + names_of(schedule_names) + " (parallel.schedule)",
       true},
      {"--chunk", "parallel.chunk", "OpenMP chunk in blocks, 0 = default (parallel.chunk)", true},
      {"--partitioner", "parallel.partitioner",
       "TBB partitioner: " + names_of(partitioner_names) + " (parallel.partitioner)", true},
      {"--force-mode", "parallel.force_mode", "force loop: " + names_of(force_mode_names) + " (parallel.force_mode)",
       true},
      {"--grain", "parallel.grain", "particles per parallel block (parallel.grain)", true},
  };
}

// The override for a keyed option: a number as a TOML integer (its range is checked as the
// key's), anything else as a string (checked against the key's names).
std::string keyed_override(const char* key, const std::string& v) {
  long n = 0;
  if (parse_long(v, n)) return std::string(key) + "=" + v;
  std::string quoted;
  for (char ch : v) {
    if (ch == '"' || ch == '\\') quoted += '\\';
    quoted += ch;
  }
  return std::string(key) + "=\"" + quoted + "\"";
}

}  // namespace

Command parse_command_line(const std::vector<std::string>& args) {
  Command a;
  if (args.empty()) throw InputError("missing command (see grainflow --help)");
  const std::vector<std::string> commands = {"run", "resume", "config"};
  const std::string& first = args[0];
  if (first == "--version" || first == "version") {
    a.command = "version";
    return a;
  }
  if (first == "--help" || first == "-h" || first == "help") {
    a.command = "help";
    a.help = usage_text;
    return a;
  }
  if (std::find(commands.begin(), commands.end(), first) == commands.end())
    throw InputError("unknown command '" + first + "'" + did_you_mean(first, commands) + " (see grainflow --help)");
  a.command = first;

  CLI::App app("grainflow " + std::string(version()) + ": " +
                   (a.command == "run"      ? "run CONFIG.toml into a run directory"
                    : a.command == "resume" ? "continue the run in DIR from its newest valid checkpoint"
                                            : "print the effective configuration (file, --set, defaults) as TOML"),
               "grainflow " + a.command);
  app.set_help_flag("-h,--help", "print this help and exit");
  std::vector<std::string> names = {"--help", "-h"};
  auto add = [&](CLI::Option* o, const std::string& name) {
    names.push_back(name);
    return o;
  };
  const bool is_run = a.command == "run", is_resume = a.command == "resume", is_config = a.command == "config";
  add(app.add_option(is_resume ? "DIR" : "CONFIG", a.target,
                     is_resume ? "the run directory to continue" : "the configuration file (TOML)"),
      is_resume ? "DIR" : "CONFIG")
      ->type_name("");
  std::vector<std::string> sets;
  add(app.add_option("--set", sets,
                     is_resume ? "change a key on resume: simulation.steps, trace_every, the "
                                 "output cadences, parallel.* (repeatable)"
                               : "override a key of the file: SECTION.KEY=VALUE (repeatable)")
          ->type_name("SECTION.KEY=VALUE")
          ->expected(1)
          ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll),
      "--set");
  std::string steps, max_memory;
  add(app.add_option("--steps", steps,
                     is_resume ? "run N more steps from the checkpoint (default: up to simulation.steps)"
                               : "steps to run (simulation.steps)")
          ->type_name("N"),
      "--steps");
  add(app.add_flag("--quiet", a.quiet, "no start line, progress or closing line on stderr"), "--quiet");
  std::string out_resume;
  if (is_run) {
    add(app.add_option("--out", a.out, "the run directory (default out/<config name>); it belongs to this run")
            ->type_name("DIR"),
        "--out");
    add(app.add_flag("--overwrite", a.overwrite, "replace another run's files in --out (they are deleted)"),
        "--overwrite");
    add(app.add_option("--max-memory", max_memory,
                       "refuse a run estimated above SIZE (bytes, or with K, M, G; default: the available memory)")
            ->type_name("SIZE"),
        "--max-memory");
  }
  if (is_resume) add(app.add_option("--out", out_resume, "(not with resume: the run stays in DIR)"), "--out");
  if (is_config)
    add(app.add_flag("--defaults", a.defaults, "print every key with its default (no CONFIG)"), "--defaults");
  const std::vector<Keyed> keyed = keyed_options();
  std::vector<std::string> keyed_values(keyed.size());
  for (std::size_t k = 0; k < keyed.size(); ++k) {
    if (is_resume && !keyed[k].on_resume) continue;
    add(app.add_option(keyed[k].option, keyed_values[k], keyed[k].help)
            ->type_name("VALUE")
            ->expected(1)
            ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll),
        keyed[k].option);
  }
  app.footer(
      "Every option but --out, --overwrite, --max-memory and --quiet is a shorthand for a config key "
      "(--threads 2 is --set parallel.threads=2) and is validated like the file. grainflow config --defaults lists "
      "every key; README.md documents them.");

  // Unknown options first, with a suggestion (CLI11 would only say they were not expected).
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& s = args[i];
    if (s.size() < 2 || s[0] != '-' || (s[1] >= '0' && s[1] <= '9')) continue;
    const std::string name = s.substr(0, s.find('='));
    if (std::find(names.begin(), names.end(), name) == names.end())
      throw InputError("unknown option '" + s + "'" + did_you_mean(name, names) + " (see grainflow " + a.command +
                       " --help)");
  }
  try {
    std::vector<std::string> rev(args.rbegin(), args.rend() - 1);  // CLI11 takes them reversed
    app.parse(rev);
  } catch (const CLI::CallForHelp&) {
    a.help = app.help();
    a.command = "help";
    return a;
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    if (what.find("not expected") != std::string::npos) {
      for (std::size_t i = 1; i < args.size(); ++i)
        if (!args[i].empty() && args[i] != a.target && args[i][0] != '-') {
          // A second positional argument.
          throw InputError("unexpected argument '" + args[i] + "' (see grainflow " + a.command + " --help)");
        }
    }
    // "--steps: 1 required N missing" -> "option --steps needs a value"
    if (what.rfind("--", 0) == 0 && what.find("required") != std::string::npos &&
        what.find("missing") != std::string::npos)
      throw InputError("option " + what.substr(0, what.find(':')) + " needs a value (see grainflow " + a.command +
                       " --help)");
    throw InputError(what + " (see grainflow " + a.command + " --help)");
  }
  // Overrides in the order given (--set and the shorthands interleaved: the later one wins), read
  // from the arguments themselves once CLI11 has accepted them ("--set V" or "--set=V").
  // (CLI11's parse order and its results did not always line up: the fuzzer found a crash.)
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& s = args[i];
    const auto eq = s.find('=');
    const std::string name = s.substr(0, eq);
    const Keyed* key = nullptr;
    for (const auto& k : keyed)
      if (name == k.option && (!is_resume || k.on_resume)) key = &k;
    if (name != "--set" && !key) {
      // Skip the value of the other options that take one.
      if ((s == "--out" || s == "--steps" || s == "--max-memory") && i + 1 < args.size()) ++i;
      continue;
    }
    std::string v;
    if (eq != std::string::npos) {
      v = s.substr(eq + 1);
    } else {
      if (i + 1 >= args.size())
        throw InputError("option " + s + " needs a value (see grainflow " + a.command + " --help)");
      v = args[++i];
    }
    if (key) {
      a.overrides.push_back(keyed_override(key->key, v));
      a.origins.push_back(std::string(key->option) + " " + v);
    } else {
      a.overrides.push_back(v);
      a.origins.push_back("--set " + v);
    }
  }
  if (!steps.empty() || app.count("--steps")) {
    if (!parse_long(steps, a.steps) || a.steps < 0)
      throw InputError("option --steps: bad value '" + steps + "' (a whole number of steps in 0..9223372036854775807)");
  }
  if (!max_memory.empty()) a.max_memory = parse_size("--max-memory", max_memory);
  if (is_run && app.count("--out") && a.out.empty()) throw InputError("option --out: empty directory name");
  if (is_resume && app.count("--out"))
    throw InputError("option --out " + out_resume + ": resume continues the run in DIR itself (grainflow resume DIR)");
  if (a.defaults && (!a.target.empty() || !a.overrides.empty()))
    throw InputError("config --defaults takes no CONFIG and no --set");
  if (a.target.empty() && !a.defaults)
    throw InputError(std::string("missing ") + (is_resume ? "DIR" : "CONFIG") + " (see grainflow " + a.command +
                     " --help)");
  return a;
}

}  // namespace grainflow
