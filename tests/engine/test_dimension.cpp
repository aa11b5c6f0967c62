// The engine is written for D and instantiated for D = 2 and D = 3 (3D physics: tests/system/test_spheres.cpp).
// This compiles and runs the D = 3 engine
// on two spheres and checks what the normal contact problem fixes whatever the dimension:
// a head-on collision of two equal spheres along x with the clamped linear dashpot conserves
// momentum exactly (Newton's third law, pairs evaluated once with exact negation) and leaves
// with the analytic restitution of Schwager & Poschel (2007), as in 2D.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/io/config.hpp"
#include "engine/sim/simulation.hpp"
#include "system/analytic.hpp"

using namespace grainflow;

TEST_CASE("D = 3: two spheres collide head-on with the 2D restitution, contact time and exact momentum",
          "[dimension][unit]") {
  Config c = default_config();
  c.box.walls = {false, false, false, false};
  c.gravity = {0.0, 0.0};
  c.material.grain.zeta = 0.3;
  c.simulation.integrator = IntegratorKind::verlet;
  c.simulation.dt_fraction = 0.001;
  c.simulation.detector = DetectorKind::cells;
  Particles<3> p;
  p.add(Vec<3>(0.0, 0.0, 40.0), Vec<3>(1.0, 0.0, 0.0), Vec<3>::Zero(), 1.0, 1.0, ParticleType::grain);
  p.add(Vec<3>(2.5, 0.0, 40.0), Vec<3>(-1.0, 0.0, 0.0), Vec<3>::Zero(), 1.0, 1.0, ParticleType::grain);
  SimulationT<3> sim(c, std::move(p));
  // The back and front walls (z = 0 and z = depth; a Config without box.depth gets box.width) stay
  // on: the spheres fly at mid depth, far from both.
  const double dt = sim.derived().dt;
  const long steps = static_cast<long>(std::ceil(1.5 / dt));
  long first = -1, last = -1;
  for (long s = 0; s < steps; ++s) {
    sim.step();
    const auto& l = sim.pairs();
    bool pushing = false;
    for (std::size_t k = 0; k < l.slots(); ++k) pushing |= l.active[k] && l.fn[k] > 0.0;
    if (pushing) {
      if (first < 0) first = s;
      last = s;
    }
  }
  // Contact duration: first touch until the clamped force returns to zero, in 1/omega0 with
  // omega0 = sqrt(k_n / m_eff) (the same analytic value as 2D: the normal problem is 1D).
  const double omega0 = std::sqrt(c.material.grain.kn / (0.5 * sim.particles().mass[0]));
  REQUIRE(first >= 0);
  CHECK(static_cast<double>(last - first + 1) * dt * omega0 == Approx(analytic::duration_clamped(0.3)).epsilon(2e-3));
  const auto& q = sim.particles();
  const double v_rel = q.v[1].x() - q.v[0].x();
  CHECK(v_rel / 2.0 == Approx(analytic::restitution_clamped(0.3)).epsilon(1e-3));
  const Vec<3> momentum = q.mass[0] * q.v[0] + q.mass[1] * q.v[1];
  CHECK(std::abs(momentum.x()) < 1e-12 * q.mass[0]);
  CHECK(momentum.y() == 0.0);
  CHECK(momentum.z() == 0.0);
  CHECK(sim.rebuilds() >= 1);
  CHECK(sim.state_hash() != 0);
}

#include <filesystem>
#include <fstream>

#include "engine/core/errors.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/frame_output.hpp"
#include "engine/io/text_output.hpp"

TEST_CASE("D = 3: checkpoint, restart, final state and frame", "[dimension][unit]") {
  namespace fs = std::filesystem;
  Config c = default_config();
  c.gravity = {0.0, -1.0};
  c.box.width = 8.0;
  c.box.height = 20.0;
  c.simulation.integrator = IntegratorKind::verlet;
  c.simulation.dt_fraction = 0.02;
  c.particles.count = 8;
  c.toml_text = config_to_toml(c);  // what a checkpoint stores and reads back
  auto make = [&] {
    Particles<3> p;
    for (int k = 0; k < 8; ++k)
      p.add(Vec<3>(1.5 + 1.7 * (k % 4), 1.2 + 2.1 * (k / 4), 4.0 + 0.1 * k), Vec<3>(0.1 * k, 0.0, -0.05 * k),
            Vec<3>(0.0, 0.2 * k, 0.0), 0.6, 1.0, ParticleType::grain);
    return std::make_unique<SimulationT<3>>(c, std::move(p));
  };
  const fs::path dir = fs::temp_directory_path() / "grainflow_test_dimension3";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto straight = make();
  for (int s = 0; s < 400; ++s) straight->step();
  auto first = make();
  for (int s = 0; s < 200; ++s) first->step();
  io::write_checkpoint(dir.string(), *first, "0123456789abcdef");
  const auto files = io::list_checkpoints(dir.string());
  REQUIRE(files.size() == 1);
  CHECK_THROWS_AS(io::read_checkpoint(files[0], {}), CheckpointError);  // a 3D checkpoint is not 2D
  std::string id;
  auto resumed = io::read_checkpoint_d<3>(files[0], {}, &id);
  CHECK(id == "0123456789abcdef");
  for (int s = 0; s < 200; ++s) resumed->step();
  CHECK(resumed->state_hash() == straight->state_hash());  // run 2T == run T + resume T, in 3D
  io::write_final_state((dir / "final_state.csv").string(), *resumed);
  std::ifstream in(dir / "final_state.csv");
  std::string header;
  std::getline(in, header);
  CHECK(header == "id,x,y,z,vx,vy,vz,wx,wy,wz,radius");
  const io::Frame f = io::make_frame(*resumed);
  REQUIRE(f.grains.position.size() == 8);
  CHECK(f.grains.position[3][2] == resumed->particles().x[3].z());
  fs::remove_all(dir);
}
