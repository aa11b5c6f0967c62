// The reference hashes of the sample (README "Reproducibility"): any change of a bit of the
// physics shows here and must say why in its commit. Recorded after the lever-arm and
// Verlet-wall-velocity fixes of issue 16 (before them: a910e3d1fe60e5a3 and de580e94fe8fef0d),
// then again when the sample changed from a square lattice to a poured bed (issue 15; from the
// fixes to the pour: e31798b299fcb0a9 and 6c3ec636e390d789).
#include <catch2/catch.hpp>

#include <cstdio>

#include "engine/io/config.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

std::string hash_of(const std::vector<std::string>& overrides) {
  const Config c = load_config(std::string(GRAINFLOW_SOURCE_DIR) + "/samples/brazil_nut.toml", overrides);
  auto sim = testkit::simulation(c);
  testkit::run(*sim, 12000);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(sim->state_hash()));
  return buf;
}

}  // namespace

TEST_CASE("the sample's reference hashes", "[reference][unit]") {
  CHECK(hash_of({"output.vtk=false"}) == "36dbe00cff4c3c06");
  CHECK(hash_of({"output.vtk=false", "simulation.integrator=\"gear\"", "simulation.dt_fraction=0.005"}) ==
        "ad416be50543db74");
}
