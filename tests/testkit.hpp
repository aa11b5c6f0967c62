// Helpers for the C++ tests: a config from TOML text, a simulation from a config, and running
// it for a number of steps.
#pragma once

#include <cstdlib>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "engine/io/config.hpp"
#include "engine/io/setup.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow::testkit {

inline Config config(const std::string& toml, const std::vector<std::string>& overrides = {}) {
  return parse_config(toml, "test.toml", overrides);
}

inline std::unique_ptr<Simulation> simulation(const Config& c) {
  Particles<2> p = make_particles(c);
  validate_particles(p, c);
  return std::make_unique<Simulation>(c, std::move(p));
}

inline std::unique_ptr<Simulation> simulation(const Config& c, Particles<2> p) {
  return std::make_unique<Simulation>(c, std::move(p));
}

// The same in D dimensions (simulation.dimension = 3: spheres).
template <int D>
std::unique_ptr<SimulationT<D>> simulation_d(const Config& c) {
  Particles<D> p = make_particles_d<D>(c);
  validate_particles(p, c);
  return std::make_unique<SimulationT<D>>(c, std::move(p));
}

template <int D>
void run(SimulationT<D>& s, long steps) {
  for (long i = 0; i < steps; ++i) s.step(i + 1 < steps);  // fused, as a run: nothing reads between
}

// The backends the tests generate over: GRAINFLOW_TEST_BACKENDS (comma-separated) or all
// three. The ThreadSanitizer run uses "serial,tbb" (libgomp is not instrumented).
inline std::vector<std::string> backends(std::vector<std::string> all = {"serial", "tbb", "openmp"}) {
  const char* env = std::getenv("GRAINFLOW_TEST_BACKENDS");
  if (!env || !*env) return all;
  std::vector<std::string> keep;
  std::stringstream ss(env);
  std::string b;
  while (std::getline(ss, b, ','))
    for (auto& a : all)
      if (a == b) keep.push_back(b);
  return keep;
}

// "serial", "tbb", "openmp" -> the override that selects it, with 2 threads for the parallel ones.
inline std::vector<std::string> backend_overrides(const std::string& b, int threads = 2) {
  if (b == "serial") return {"parallel.backend=\"serial\""};
  return {"parallel.backend=\"" + b + "\"", "parallel.threads=" + std::to_string(threads)};
}

}  // namespace grainflow::testkit
