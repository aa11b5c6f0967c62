// A short C++ driver of the grainflow library: three disks dropped on the floor of a box, run
// until they rest, then the results read back from the simulation. It checks them (and exits
// with 1 when one is wrong), so the install test runs it as a test.
#include <cmath>
#include <cstdio>

#include "engine/io/config.hpp"
#include "engine/sim/simulation.hpp"

int main() {
  using namespace grainflow;
  // The configuration: the same keys as a TOML file, here set from code.
  Config cfg = default_config();
  cfg.box.width = 10.0;
  cfg.box.height = 10.0;
  cfg.simulation.integrator = IntegratorKind::verlet;
  cfg.simulation.dt_fraction = integrator_info(IntegratorKind::verlet).default_dt_fraction;
  cfg.material.grain.kn = 1000.0;

  // Three disks of radius 0.5 (density per area: m = rho pi r^2).
  Particles<2> p;
  const double rho = 1.0 / pi;
  for (int k = 0; k < 3; ++k) p.add(Vec<2>(2.0 + 2.5 * k, 1.0 + k), Vec<2>::Zero(), 0.0, 0.5, rho, ParticleType::grain);

  Simulation sim(cfg, std::move(p));
  std::printf("%s\n", sim.describe().c_str());
  const long steps = static_cast<long>(std::ceil(30.0 / sim.derived().dt));
  for (long s = 0; s < steps; ++s) sim.step();

  // At rest on the floor: each disk's centre at r minus the static overlap m g / k_n.
  const Observables o = sim.observe();
  bool ok = true;
  for (std::size_t i = 0; i < sim.particles().size(); ++i) {
    const double m = sim.particles().mass[i];
    const double y = sim.particles().x[i].y(), expect = 0.5 - m * 1.0 / cfg.material.wall.kn;
    std::printf("grain %zu: y = %.6f (at rest: %.6f), |v| = %.2e\n", i, y, expect, sim.particles().v[i].norm());
    ok = ok && std::abs(y - expect) < 1e-6 && sim.particles().v[i].norm() < 1e-6;
  }
  std::printf("t = %.3f, %ld steps, kinetic energy %.3e, wall contacts %zu, state hash %016llx\n", sim.time(),
              sim.step_count(), o.kinetic, o.wall_contacts, static_cast<unsigned long long>(sim.state_hash()));
  ok = ok && o.wall_contacts == 3;
  std::printf("%s\n", ok ? "driver: ok" : "driver: WRONG RESULT");
  return ok ? 0 : 1;
}
