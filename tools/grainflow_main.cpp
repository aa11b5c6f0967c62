// The grainflow command line: `run` a configuration, `resume` a run directory, print the
// effective `config`. Every error becomes one line on stderr and a non-zero exit code (see
// engine/core/errors.hpp).
#include <csignal>
#include <filesystem>
#include <iostream>
#include <new>
#include <string>
#include <vector>

#include "engine/app/cli.hpp"
#include "engine/app/run.hpp"
#include "engine/core/errors.hpp"
#include "engine/io/config.hpp"
#ifdef GRAINFLOW_HAVE_MPI
#include "engine/app/mpi_run.hpp"
#endif

namespace {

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

}  // namespace

int main(int argc, char** argv) {
  // A closed stderr (grainflow ... 2>&1 | head -1) must not kill the process while it writes its
  // last line: during a run SIGPIPE stops the run with a checkpoint (engine/app/run.cpp);
  // outside it, writes to a closed pipe just fail.
  std::signal(SIGPIPE, SIG_IGN);
#ifdef GRAINFLOW_HAVE_MPI
  // Started by mpirun: a decomposed run, one domain per rank; every error is printed by rank 0
  // only (the others fail the same way, or follow rank 0's verdict).
  const grainflow::MpiSession mpi;
  const bool speaks = !mpi.active() || mpi.rank() == 0;
#else
  const bool speaks = true;
#endif
  try {
    const grainflow::Command a = grainflow::parse_command_line(std::vector<std::string>(argv + 1, argv + argc));
    if (a.command == "version") {
      std::cout << "grainflow " << grainflow::version() << "\n";
      return 0;
    }
    if (a.command == "help") {
      std::cout << a.help;
      return 0;
    }
    if (a.command == "config") {
      std::vector<std::string> ov = a.overrides, origins = a.origins;
      if (a.steps >= 0) {
        ov.push_back("simulation.steps=" + std::to_string(a.steps));
        origins.push_back("--steps " + std::to_string(a.steps));
      }
      const grainflow::Config c =
          a.defaults ? grainflow::default_config() : grainflow::load_config(a.target, ov, origins);
      std::cout << grainflow::config_to_toml(c);
      return 0;
    }
    grainflow::RunRequest req;
    req.quiet = a.quiet;
    req.overwrite = a.overwrite;
    req.max_memory = a.max_memory;
    if (a.command == "run") {
      std::vector<std::string> ov = a.overrides, origins = a.origins;
      if (a.steps >= 0) {
        ov.push_back("simulation.steps=" + std::to_string(a.steps));
        origins.push_back("--steps " + std::to_string(a.steps));
      }
      req.config = grainflow::load_config(a.target, ov, origins);
      req.out_dir = a.out.empty() ? "out/" + std::filesystem::path(a.target).stem().string() : a.out;
    } else {
      req.resume = true;
      req.out_dir = a.target;
      req.overrides = a.overrides;
      req.origins = a.origins;
      req.extra_steps = a.steps;
    }
#ifdef GRAINFLOW_HAVE_MPI
    if (mpi.active()) return grainflow::run_decomposed(req, mpi);
#endif
    return grainflow::run(req);
  } catch (const grainflow::Error& e) {
    if (speaks) std::cerr << "grainflow: " << one_line(e.what()) << "\n";
    return e.code;
  } catch (const std::bad_alloc&) {
    if (speaks) std::cerr << "grainflow: out of memory (see --max-memory and the memory estimate of the start line)\n";
    return grainflow::exit_io;
  } catch (const std::exception& e) {
    if (speaks) std::cerr << "grainflow: internal error: " << one_line(e.what()) << "\n";
    return 1;
  }
}
