// The engine is written for D and instantiated for D = 2 and D = 3; 3D physics (spheres'
// generator, quaternions, outputs) is the 3D issue's. This compiles and runs the D = 3 engine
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

TEST_CASE("D = 3: two spheres collide head-on with the 2D restitution and exact momentum", "[dimension][unit]") {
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
  // The back and front walls (z = 0 and z = depth = box.width until a box.depth key exists) stay
  // on: the spheres fly at mid depth, far from both.
  const double dt = sim.derived().dt;
  const long steps = static_cast<long>(std::ceil(1.5 / dt));
  for (long s = 0; s < steps; ++s) sim.step();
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
