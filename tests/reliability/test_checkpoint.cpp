// Checkpoints in process: a restored simulation holds every state array bit for bit, continues
// exactly like an uninterrupted one (each backend and integrator), and damaged or unsafe files
// are rejected with a message naming the file. Also the particle CSV reader on text.
#include <catch2/catch.hpp>

#include <stdlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "engine/core/errors.hpp"
#include "engine/io/checkpoint.hpp"
#include "testkit.hpp"

using namespace grainflow;
namespace fs = std::filesystem;

namespace {

// A small shaken, dense, frictional bed: contacts, sliding, wall springs, energy budget and the
// convection accumulators are all live after a few hundred steps.
const char* bed_toml = R"(
[simulation]
dt_fraction = 0.02
energy_budget = true
trace_every = 50
[particles]
count = 200
polydispersity = 0.2
layout = "random"
gap = 0.01
velocity_spread = 1.0
seed = 5
intruder_factor = 2.0
[material]
friction = 0.5
tangential_damping = 0.1
[walls]
friction = 0.3
[box]
width = 22.0
height = 60.0
[shaking]
gamma = 2.0
period_steps = 300
start_steps = 50
[gravity]
vector = [0.0, -10.0]
[observe]
convection_nx = 4
convection_ny = 6
convection_every = 5
)";

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

struct TempDir {
  std::string path;
  TempDir() {
    std::string t = (fs::temp_directory_path() / "grainflow-ckpt-XXXXXX").string();
    REQUIRE(mkdtemp(t.data()) != nullptr);
    path = t;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Every array that the next step reads, compared bit for bit; returns the first that differs.
std::string first_difference(Simulation& a, Simulation& b) {
  const auto &p = a.particles(), &q = b.particles();
  const std::pair<const char*, std::pair<const std::vector<Vec<2>>*, const std::vector<Vec<2>>*>> vecs[] = {
      {"x", {&p.x, &q.x}},    {"v", {&p.v, &q.v}},    {"d2", {&p.d2, &q.d2}}, {"d3", {&p.d3, &q.d3}},
      {"d4", {&p.d4, &q.d4}}, {"d5", {&p.d5, &q.d5}}, {"f", {&p.f, &q.f}}};
  for (auto& [name, ab] : vecs)
    if (!same_bits(*ab.first, *ab.second)) return name;
  const std::pair<const char*, std::pair<const std::vector<double>*, const std::vector<double>*>> scal[] = {
      {"q", {&p.q, &q.q}},          {"w", {&p.w, &q.w}},
      {"q2", {&p.q2, &q.q2}},       {"q3", {&p.q3, &q.q3}},
      {"q4", {&p.q4, &q.q4}},       {"q5", {&p.q5, &q.q5}},
      {"tau", {&p.tau, &q.tau}},    {"radius", {&p.radius, &q.radius}},
      {"mass", {&p.mass, &q.mass}}, {"inertia", {&p.inertia, &q.inertia}}};
  for (auto& [name, ab] : scal)
    if (!same_bits(*ab.first, *ab.second)) return name;
  if (!same_bits(p.type, q.type)) return "type";
  if (!same_bits(p.material, q.material)) return "material";
  if (!same_bits(a.pairs().row, b.pairs().row)) return "pairs.row";
  if (!same_bits(a.pairs().partner, b.pairs().partner)) return "pairs.partner";
  if (!same_bits(a.pairs().history_old, b.pairs().history_old)) return "pairs.history_old";
  if (!same_bits(a.wall_history(), b.wall_history())) return "wall_history";
  if (!same_bits(a.reference_positions(), b.reference_positions())) return "reference_positions";
  const DynamicState &s = a.dynamic_state(), &t = b.dynamic_state();
  if (s.step != t.step || s.steps_since_rebuild != t.steps_since_rebuild || s.rebuilds != t.rebuilds)
    return "step counters";
  if (std::memcmp(&s.time, &t.time, sizeof s.time) != 0) return "time";
  if (std::memcmp(&s.energy, &t.energy, sizeof s.energy) != 0) return "energy budget";
  if (!same_bits(a.convection().vx, b.convection().vx) || !same_bits(a.convection().vy, b.convection().vy) ||
      !same_bits(a.convection().count, b.convection().count))
    return "convection";
  if (a.state_hash() != b.state_hash()) return "state_hash";
  return "";
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

}  // namespace

TEST_CASE("a restored checkpoint continues exactly like the uninterrupted run", "[checkpoint]") {
  const std::string integrator = GENERATE("gear", "verlet");
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  // 1: a steel intruder (the material ids are state); 2: and walls of other laws (the wall
  // histories at the largest of their laws' strides).
  const int variant = GENERATE(0, 1, 2);
  CAPTURE(integrator, backend, variant);
  auto ov = with(testkit::backend_overrides(backend), {"simulation.integrator=\"" + integrator + "\""});
  if (variant >= 1)
    ov =
        with(ov, {"materials.steel.kn=2500.0", "materials.steel.density=1.0", "particles.intruder_material=\"steel\""});
  if (variant == 2)
    ov = with(ov, {"walls.bottom.law=\"hertz\"", "walls.bottom.youngs_modulus=20000.0",
                   "walls.left.law=\"linear-epsd\"", "walls.left.rolling_friction=0.2"});
  const Config cfg = testkit::config(bed_toml, ov);
  const long n1 = 500, n2 = 300;

  auto straight = testkit::simulation(cfg);
  testkit::run(*straight, n1 + n2);

  auto first = testkit::simulation(cfg);
  testkit::run(*first, n1);
  REQUIRE(first->count_contacts() > 20);
  REQUIRE(first->observe().sliding > 0);
  REQUIRE(first->observe().wall_contacts > 0);
  TempDir dir;
  io::write_checkpoint(dir.path, *first);
  const auto files = io::list_checkpoints(dir.path);
  REQUIRE(files.size() == 1);
  auto resumed = io::read_checkpoint(files[0], {});
  CHECK(resumed->config().toml_text == first->config().toml_text);
  CHECK(first_difference(*first, *resumed) == "");  // the restore itself is exact

  testkit::run(*first, n2);
  testkit::run(*resumed, n2);
  CHECK(first_difference(*straight, *resumed) == "");
  CHECK(first_difference(*straight, *first) == "");
}

TEST_CASE("a checkpoint may be resumed on another backend", "[checkpoint]") {
  const Config cfg = testkit::config(bed_toml, {"simulation.integrator=\"verlet\""});
  auto straight = testkit::simulation(cfg);
  testkit::run(*straight, 500);
  auto first = testkit::simulation(cfg);
  testkit::run(*first, 250);
  TempDir dir;
  io::write_checkpoint(dir.path, *first);
  const std::string other = testkit::backends().back();
  auto resumed = io::read_checkpoint(io::list_checkpoints(dir.path).at(0), testkit::backend_overrides(other));
  CHECK(to_string(resumed->config().parallel.backend) == other);
  testkit::run(*resumed, 250);
  CHECK(first_difference(*straight, *resumed) == "");
}

TEST_CASE("checkpoints: the newest two are kept, damaged ones are rejected by name", "[checkpoint]") {
  const Config cfg = testkit::config(bed_toml, {"particles.count=60", "box.width=12.0"});
  auto sim = testkit::simulation(cfg);
  TempDir dir;
  for (int k = 0; k < 3; ++k) {
    testkit::run(*sim, 20);
    io::write_checkpoint(dir.path, *sim);
  }
  auto files = io::list_checkpoints(dir.path);
  REQUIRE(files.size() == 2);
  CHECK(files[0].find("checkpoint-000000000060.gfc") != std::string::npos);
  CHECK(files[1].find("checkpoint-000000000040.gfc") != std::string::npos);
  const std::string good_new = read_bytes(files[0]), good_old = read_bytes(files[1]);

  auto expect_error = [](const std::string& path, const std::string& what) {
    try {
      io::read_checkpoint(path, {});
      FAIL("no error for " << what);
    } catch (const CheckpointError& e) {
      const std::string msg = e.what();
      CAPTURE(msg);
      CHECK(e.code == exit_checkpoint);
      CHECK(msg.find(path) != std::string::npos);
      CHECK(msg.find(what) != std::string::npos);
    }
  };
  SECTION("a flipped payload byte fails the checksum; resume falls back to the older file") {
    std::string bad = good_new;
    bad[bad.size() / 2] ^= 0x10;
    write_bytes(files[0], bad);
    expect_error(files[0], "checksum mismatch");
    auto sim2 = io::load_newest_checkpoint(dir.path, {});
    CHECK(sim2->step_count() == 40);
    SECTION("both damaged: one error naming both files") {
      std::string bad_old = good_old;
      bad_old[100] ^= 0x01;
      write_bytes(files[1], bad_old);
      try {
        io::load_newest_checkpoint(dir.path, {});
        FAIL("no error");
      } catch (const CheckpointError& e) {
        const std::string msg = e.what();
        CHECK(msg.find(files[0]) != std::string::npos);
        CHECK(msg.find(files[1]) != std::string::npos);
        CHECK(msg.find('\n') == std::string::npos);
      }
    }
  }
  SECTION("truncated") {
    write_bytes(files[0], good_new.substr(0, good_new.size() - 9));
    expect_error(files[0], "truncated");
  }
  SECTION("not a checkpoint") {
    write_bytes(files[0], "hello, world\n" + good_new);
    expect_error(files[0], "bad header");
  }
  SECTION("another format version") {
    std::string bad = good_new;
    bad[8] = 99;
    write_bytes(files[0], bad);
    expect_error(files[0], "format version 99");
  }
  SECTION("empty") {
    write_bytes(files[0], "");
    expect_error(files[0], "bad header");
  }
  SECTION("missing directory") { CHECK_THROWS_AS(io::load_newest_checkpoint(dir.path + "/nope", {}), CheckpointError); }
}

TEST_CASE("checkpoints that would be unsafe to run on are refused", "[checkpoint]") {
  const Config cfg = testkit::config(bed_toml, {"particles.count=60", "box.width=12.0"});
  auto sim = testkit::simulation(cfg);
  testkit::run(*sim, 10);
  TempDir dir;
  SECTION("a non-finite state (the last state of a failed run)") {
    sim->particles_mut().v[7].x() = std::numeric_limits<double>::quiet_NaN();
    io::write_checkpoint(dir.path, *sim);
    const auto path = io::list_checkpoints(dir.path).at(0);
    try {
      io::read_checkpoint(path, {});
      FAIL("no error");
    } catch (const CheckpointError& e) {
      CHECK(std::string(e.what()).find("particle 7 has a non-finite state") != std::string::npos);
    }
  }
  SECTION("a convection grid changed by an override would overrun the accumulators") {
    io::write_checkpoint(dir.path, *sim);
    const auto path = io::list_checkpoints(dir.path).at(0);
    CHECK_THROWS_AS(io::read_checkpoint(path, {"observe.convection_nx=9"}), InputError);
    CHECK_NOTHROW(io::read_checkpoint(path, {"parallel.backend=\"tbb\""}));
  }
  SECTION("a bad override is an input error, not a damaged checkpoint") {
    io::write_checkpoint(dir.path, *sim);
    CHECK_THROWS_AS(io::load_newest_checkpoint(dir.path, {"material.kn=-1"}), InputError);
  }
}

TEST_CASE("particle CSV text: good files parse, bad ones name the line", "[csv]") {
  auto p = read_particle_csv_text("x, y, radius, vx\n1,2,0.5,0.25\n\n3,4.5,0.5,-1\r\n", "beds.csv", 1.0);
  REQUIRE(p.size() == 2);
  CHECK(p.x[1].y() == 4.5);
  CHECK(p.v[0].x() == 0.25);
  CHECK(p.mass[0] == Approx(3.14159265358979 * 0.25));
  auto error_of = [](const std::string& text) {
    try {
      read_particle_csv_text(text, "beds.csv", 1.0);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK(error_of("") == "beds.csv:1: empty particle file (expected a header x,y,radius)");
  CHECK(error_of("x,y\n1,2\n") == "beds.csv:1: header lacks column 'radius'");
  CHECK(error_of("x,y,radius,x\n") == "beds.csv:1: column 'x' appears twice in the header");
  CHECK(error_of("x,y,radius\n") == "beds.csv: no particles (only a header)");
  CHECK(error_of("x,y,radius\n1,2,1\n3,4") == "beds.csv:3: expected 3 columns, found 2 (truncated row?)");
  CHECK(error_of("x,y,radius\n1,nan,1\n") == "beds.csv:2: column 'y' has bad value 'nan'");
  CHECK(error_of("x,y,radius\n1,2,big\n") == "beds.csv:2: column 'radius' has bad value 'big'");
  CHECK(error_of("x,y,radius\n1,2,1e999\n") == "beds.csv:2: column 'radius' has bad value '1e999'");
  CHECK(error_of("x,y,radius\n1,2,-1\n").rfind("beds.csv:2: column 'radius' has bad value", 0) == 0);
  CHECK(error_of(std::string("x,y,radius\n1,2,1\0junk\n", 22)).rfind("beds.csv:2: column 'radius' has bad value", 0) ==
        0);
}
