// The grainflow command line: `run` a configuration, `resume` a run directory. Every error
// becomes one line on stderr and a non-zero exit code (see engine/errors.hpp).
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "engine/app/run.hpp"
#include "engine/core/errors.hpp"
#include "engine/io/config.hpp"

namespace {

const char* usage =
    "usage: grainflow run CONFIG.toml [--out DIR] [--set SECTION.KEY=VALUE]... [--steps N]\n"
    "                 [--backend serial|tbb|openmp] [--threads N] [--detector all-pairs|verlet-list|cells]\n"
    "                 [--integrator gear|verlet] [--schedule static|dynamic|guided] [--chunk N]\n"
    "                 [--partitioner auto|simple|static|affinity] [--force-mode pair-twice|slots] [--quiet]\n"
    "       grainflow resume DIR [--steps N] [--set ...] [--backend B] [--threads N] [--quiet]\n"
    "       grainflow config CONFIG.toml [--set SECTION.KEY=VALUE]...   (the effective configuration as TOML)\n"
    "       grainflow config --defaults                                (every key with its default)\n"
    "       grainflow --version\n";

// Messages quote user input (TOML strings, CSV cells) that may hold line breaks: keep one line.
std::string one_line(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (ch == '\n')
      out += "\\n";
    else if (ch == '\r')
      out += "\\r";
    else if (static_cast<unsigned char>(ch) < 0x20 && ch != '\t')
      out += '?';
    else
      out += ch;
  }
  return out;
}

struct Args {
  std::string command, target, out;
  std::vector<std::string> overrides;
  long steps = -1;
  bool quiet = false;
};

Args parse(int argc, char** argv) {
  Args a;
  if (argc < 2) throw grainflow::InputError("missing command (see grainflow --help)");
  a.command = argv[1];
  // Options that are shorthands for a config key.
  const std::vector<std::pair<const char*, const char*>> keyed = {{"--backend", "parallel.backend"},
                                                                  {"--threads", "parallel.threads"},
                                                                  {"--detector", "simulation.detector"},
                                                                  {"--integrator", "simulation.integrator"},
                                                                  {"--schedule", "parallel.schedule"},
                                                                  {"--chunk", "parallel.chunk"},
                                                                  {"--partitioner", "parallel.partitioner"},
                                                                  {"--force-mode", "parallel.force_mode"},
                                                                  {"--grain", "parallel.grain"}};
  for (int i = 2; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw grainflow::InputError("option " + s + " needs a value");
      return argv[++i];
    };
    bool matched = false;
    for (auto& [opt, key] : keyed)
      if (s == opt) {
        std::string v = value();
        const bool numeric = !v.empty() && v.find_first_not_of("0123456789") == std::string::npos;
        a.overrides.push_back(std::string(key) + "=" + (numeric ? v : "\"" + v + "\""));
        matched = true;
      }
    if (matched) continue;
    if (s == "--out")
      a.out = value();
    else if (s == "--set")
      a.overrides.push_back(value());
    else if (s == "--steps") {
      const std::string v = value();
      char* end = nullptr;
      a.steps = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end || a.steps < 0) throw grainflow::InputError("option --steps: bad value '" + v + "'");
    } else if (s == "--quiet")
      a.quiet = true;
    else if (!s.empty() && s[0] == '-')
      throw grainflow::InputError("unknown option '" + s + "' (see grainflow --help)");
    else if (a.target.empty())
      a.target = s;
    else
      throw grainflow::InputError("unexpected argument '" + s + "'");
  }
  if (a.target.empty())
    throw grainflow::InputError(std::string("missing ") + (a.command == "resume" ? "DIR" : "CONFIG") +
                                " (see grainflow --help)");
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && (!std::strcmp(argv[1], "--version") || !std::strcmp(argv[1], "version"))) {
    std::cout << "grainflow " << grainflow::version() << "\n";
    return 0;
  }
  if (argc >= 2 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help"))) {
    std::cout << usage;
    return 0;
  }
  try {
    if (argc >= 3 && !std::strcmp(argv[1], "config") && !std::strcmp(argv[2], "--defaults")) {
      if (argc > 3) throw grainflow::InputError(std::string("unexpected argument '") + argv[3] + "' after --defaults");
      std::cout << grainflow::config_to_toml(grainflow::default_config());
      return 0;
    }
    const Args a = parse(argc, argv);
    grainflow::RunRequest req;
    req.quiet = a.quiet;
    if (a.command == "run") {
      std::vector<std::string> ov = a.overrides;
      if (a.steps >= 0) ov.push_back("simulation.steps=" + std::to_string(a.steps));
      req.config = grainflow::load_config(a.target, ov);
      req.out_dir = a.out.empty() ? "out/" + std::filesystem::path(a.target).stem().string() : a.out;
    } else if (a.command == "config") {
      std::vector<std::string> ov = a.overrides;
      if (a.steps >= 0) ov.push_back("simulation.steps=" + std::to_string(a.steps));
      std::cout << grainflow::config_to_toml(grainflow::load_config(a.target, ov));
      return 0;
    } else if (a.command == "resume") {
      req.resume = true;
      req.out_dir = a.target;
      req.overrides = a.overrides;
      req.extra_steps = a.steps;
    } else {
      throw grainflow::InputError("unknown command '" + a.command + "' (see grainflow --help)");
    }
    return grainflow::run(req);
  } catch (const grainflow::Error& e) {
    std::cerr << "grainflow: " << one_line(e.what()) << "\n";
    return e.code;
  } catch (const std::exception& e) {
    std::cerr << "grainflow: internal error: " << one_line(e.what()) << "\n";
    return 1;
  }
}
