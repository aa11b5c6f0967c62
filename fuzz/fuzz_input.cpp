// libFuzzer entry point over grainflow's input readers. The first byte picks the reader (its
// value mod 6, so the seeds in fuzz/corpus start with an ASCII digit), the rest is its text:
//   0  parse_config(text)
//   1  parse_config(toml, overrides): text = TOML, a line "---", then one override per line
//   2  read_particle_csv_text(text) and, when it parses, the start-up checks in the default box
//   3  parse_config(text) and, for a small system, particles, start-up checks and 3 steps
//   4  parse_command_line(one argument per line)
//   5  read_checkpoint(the text as a checkpoint file), as resume reads it
// Rejecting input with grainflow::Error (what the command line reports as exit 2..5) is fine;
// anything else (another exception, a sanitizer report, a hang) is a bug.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "engine/app/cli.hpp"
#include "engine/core/errors.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/config.hpp"
#include "engine/io/setup.hpp"
#include "engine/sim/simulation.hpp"

namespace {

using namespace grainflow;

void config_with_overrides(const std::string& text) {
  const std::string sep = "\n---\n";
  const auto at = text.find(sep);
  std::vector<std::string> overrides;
  if (at != std::string::npos) {
    std::istringstream rest(text.substr(at + sep.size()));
    std::string line;
    while (std::getline(rest, line))
      if (!line.empty()) overrides.push_back(line);
  }
  parse_config(text.substr(0, at), "fuzz.toml", overrides);
}

void particles_csv(const std::string& text) {
  Particles<2> p = read_particle_csv_text(text, "fuzz.csv", 1.0);
  if (p.size() > 2000) return;
  const Config c = parse_config("[particles]\nfile = \"fuzz.csv\"\n", "fuzz.toml");
  validate_particles(p, c);
}

void small_run(const std::string& text) {
  const Config c = parse_config(text, "fuzz.toml", {"parallel.backend=\"serial\"", "parallel.threads=1"});
  // Keep each input cheap: few grains, a small convection grid, no particle file.
  if (!c.particles.file.empty() || c.particles.count > 100) return;
  if (static_cast<long>(c.observe.convection_nx) * c.observe.convection_ny > 4096) return;
  Particles<2> p = make_particles(c);
  validate_particles(p, c);
  Simulation sim(c, std::move(p));
  for (int k = 0; k < 3; ++k) {
    sim.step();
    if (!sim.check_guards().empty()) break;
    sim.sample_convection();  // as the run loop does: after the guards
  }
  sim.observe();
}

// The command line: one argument per line.
void command_line(const std::string& text) {
  std::vector<std::string> args;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line) && args.size() < 64) args.push_back(line);
  parse_command_line(args);
}

// resume's reader on arbitrary bytes as a checkpoint file (and with an override).
void checkpoint_file(const std::string& text) {
  static const std::string path = [] {
    char name[] = "/tmp/grainflow-fuzz-XXXXXX";
    const int fd = ::mkstemp(name);
    if (fd >= 0) ::close(fd);
    return std::string(name);
  }();
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
  }
  try {
    io::read_checkpoint(path, {});
  } catch (const grainflow::Error&) {
  }
  io::read_checkpoint(path, {"parallel.threads=1"});
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const int mode = data[0] % 6;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (mode) {
      case 0:
        parse_config(text, "fuzz.toml");
        break;
      case 1:
        config_with_overrides(text);
        break;
      case 2:
        particles_csv(text);
        break;
      case 3:
        small_run(text);
        break;
      case 4:
        command_line(text);
        break;
      default:
        checkpoint_file(text);
        break;
    }
  } catch (const grainflow::Error&) {
    // A rejected input: what the command line turns into one line and exit code 2..5.
  }
  return 0;
}
