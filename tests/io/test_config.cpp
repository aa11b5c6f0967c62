// Configuration: defaults, overrides, and the one-line errors that name key and value.
#include <catch2/catch.hpp>

#include "engine/core/errors.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {
std::string error_of(const std::string& toml, const std::vector<std::string>& ov = {}) {
  try {
    testkit::config(toml, ov);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
const char* base = "[particles]\ncount = 10\n";
}  // namespace

TEST_CASE("overrides are applied and validated like the file", "[config]") {
  const Config c = testkit::config(base, {"material.kn=2000", "simulation.detector=\"verlet-list\"", "box.top=true"});
  CHECK(c.material.grain.kn == 2000.0);
  CHECK(c.material.wall.kn == 2000.0);  // [walls] defaults to [material]
  CHECK(c.simulation.detector == DetectorKind::verlet_list);
  CHECK(c.box.walls[1]);
  CHECK_THAT(error_of(base, {"material.kn=-1"}), Catch::Contains("material.kn") && Catch::Contains("-1"));
  CHECK_THAT(error_of(base, {"nokey"}), Catch::Contains("section.key=value"));
}

TEST_CASE("bad keys and values name the key and the value", "[config]") {
  CHECK_THAT(error_of("[particles]\ncount = 10\ncolour = 3\n"),
             Catch::Contains("particles.colour") && Catch::Contains("unknown key"));
  CHECK_THAT(error_of("[particle]\ncount = 10\n"), Catch::Contains("unknown section [particle]"));
  CHECK_THAT(error_of("[particles]\ncount = \"ten\"\n"),
             Catch::Contains("particles.count") && Catch::Contains("integer"));
  CHECK_THAT(error_of("[particles]\ncount = 10\nradius = -1.0\n"),
             Catch::Contains("particles.radius") && Catch::Contains("> 0"));
  CHECK_THAT(error_of("[particles]\ncount = 0\n"), Catch::Contains("particles.count"));
  CHECK_THAT(error_of(std::string(base) + "[material]\nkt = -1\n"), Catch::Contains("material.kt"));
  CHECK_THAT(error_of(std::string(base) + "[material]\nfriction = -0.1\n"), Catch::Contains("material.friction"));
  CHECK_THAT(error_of(std::string(base) + "[walls]\ndamping = -1\n"), Catch::Contains("walls.damping"));
  CHECK_THAT(error_of(std::string(base) + "[simulation]\ndt = 0\n"), Catch::Contains("simulation.dt"));
  CHECK_THAT(error_of(std::string(base) + "[simulation]\ndetector = \"octree\"\n"),
             Catch::Contains("one of all-pairs, verlet-list, cells"));
  CHECK_THAT(error_of("[particles]\ncount = 10\npolydispersity = 1.0\n"), Catch::Contains("particles.polydispersity"));
  CHECK_THAT(error_of(std::string(base) + "[shaking]\ngamma = -1\nperiod = 1\n"), Catch::Contains("shaking.gamma"));
  CHECK_THAT(error_of(std::string(base) + "[shaking]\ngamma = 1\n"), Catch::Contains("shaking.period"));
  CHECK_THAT(error_of("[particles\ncount = 1\n"), Catch::Contains("test.toml:1") && Catch::Contains("malformed TOML"));
  // Two damping keys in one section are ambiguous; the lever arm and the wall velocity are choices.
  CHECK_THAT(error_of(std::string(base) + "[material]\ndamping = 0.5\ndamping_per_mass = 40.0\n"),
             Catch::Contains("material.damping_per_mass") && Catch::Contains("40") && Catch::Contains("either"));
  CHECK(testkit::config(std::string(base) + "[material]\ndamping = 0.0\ndamping_per_mass = 40.0\n")
            .material.grain.damping_per_mass == 40.0);
  CHECK_THAT(error_of(std::string(base) + "[material]\nlever_arm = \"centre\"\n"),
             Catch::Contains("material.lever_arm") && Catch::Contains("contact_point, radius"));
  CHECK_THAT(error_of(std::string(base) + "[shaking]\nwall_velocity = \"late\"\n"),
             Catch::Contains("shaking.wall_velocity") && Catch::Contains("grains, end_of_step"));
  CHECK_THAT(error_of(std::string(base) + "[material]\nlaw = \"hertz\"\ndamping_per_mass = 1.0\n"),
             Catch::Contains("material.damping_per_mass"));
}

TEST_CASE("the time step derives from the collision time of the lightest pair", "[config]") {
  const Config c =
      testkit::config("[particles]\ncount = 50\npolydispersity = 0.05\n[simulation]\nintegrator = \"verlet\"\n");
  auto sim = testkit::simulation(c);
  double m_min = 1e9;
  for (double m : sim->particles().mass) m_min = std::min(m_min, m);
  const double tc = M_PI / std::sqrt(1000.0 / (0.5 * m_min));
  CHECK(sim->derived().collision_time == Approx(tc).epsilon(1e-12));
  CHECK(sim->derived().dt == Approx(0.1 * tc).epsilon(1e-12));  // the paper's t_c / 10 (Verlet default)
  const Config g = testkit::config("[particles]\ncount = 50\n");
  CHECK(testkit::simulation(g)->derived().dt == Approx(0.005 * testkit::simulation(g)->derived().collision_time));
  // Above t_c / 5 is refused unless explicitly allowed.
  const Config big = testkit::config("[particles]\ncount = 50\n[simulation]\ndt_fraction = 0.3\n");
  CHECK_THROWS_AS(testkit::simulation(big), InputError);
  const Config ok =
      testkit::config("[particles]\ncount = 50\n[simulation]\ndt_fraction = 0.3\nallow_large_dt = true\n");
  CHECK_NOTHROW(testkit::simulation(ok));
}

TEST_CASE("a generated bed with an intruder fits the box and fails when it cannot", "[config][setup]") {
  const Config c =
      testkit::config("[particles]\ncount = 200\npolydispersity = 0.05\nintruder_factor = 3.0\n[box]\nwidth = 30.0\n");
  const auto p = make_particles(c);
  REQUIRE(p.size() == 201);
  CHECK(p.type.back() == ParticleType::intruder);
  CHECK(p.radius.back() == Approx(3.0 * 1.05));
  CHECK(p.x.back().x() == Approx(15.0));
  CHECK_NOTHROW(validate_particles(p, c));
  const Config full = testkit::config("[particles]\ncount = 2000\n[box]\nwidth = 20.0\nheight = 20.0\ntop = true\n");
  CHECK_THROWS_WITH(make_particles(full), Catch::Contains("particles.count") && Catch::Contains("fit"));
}
