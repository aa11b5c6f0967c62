// Velocity Verlet from the start state: a grain in free fall (no contact) has, after n steps,
// v = v0 + g n dt and x = x0 + v0 t + g t^2 / 2 (t = n dt), because velocity Verlet integrates a
// constant acceleration exactly (Swope, Andersen, Berens & Wilson, J. Chem. Phys. 76 (1982) 637;
// Allen & Tildesley, Computer Simulation of Liquids (1987) 3.2.1) - provided its first half kick
// uses a(0). grainflow used to start from stored accelerations of zero: the velocity then lagged
// by g dt / 2 for the whole flight (found against the LAMMPS twin, docs/bench/peer_3d.md). Both
// dimensions, every backend.
#include <catch2/catch.hpp>

#include <cmath>

#include "testkit.hpp"

using namespace grainflow;

namespace {

template <int D>
Config fall_config(const std::string& backend) {
  std::string toml = std::string(R"(
[simulation]
integrator = "verlet"
dimension = )") + std::to_string(D) +
                     R"(
[particles]
count = 1
[box]
width = 20.0
height = 400.0
)" + (D == 3 ? "depth = 20.0\n" : "");
  return testkit::config(toml, testkit::backend_overrides(backend));
}

template <int D>
void check_fall(const std::string& backend) {
  const Config c = fall_config<D>(backend);
  Particles<D> p;
  Vec<D> x0 = Vec<D>::Zero(), v0 = Vec<D>::Zero();
  x0[0] = 10.0;
  x0[1] = 300.0;
  if constexpr (D == 3) x0[2] = 10.0;  // clear of the back and front walls
  v0[0] = 0.25;
  v0[1] = 1.5;
  Spin<D> w0;
  if constexpr (D == 2)
    w0 = 0.0;
  else
    w0 = Spin<D>::Zero();
  p.add(x0, v0, w0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = std::make_unique<SimulationT<D>>(c, std::move(p));
  const double dt = sim->derived().dt, g = -1.0;
  const long n = 400;
  testkit::run(*sim, n);
  const double t = static_cast<double>(n) * dt;
  const auto& q = sim->particles();
  CAPTURE(backend, D, dt, q.v[0][1], v0[1] + g * t);
  CHECK(q.v[0][1] == Approx(v0[1] + g * t).epsilon(1e-12));
  CHECK(q.v[0][0] == Approx(v0[0]).epsilon(1e-15));
  CHECK(q.x[0][1] == Approx(x0[1] + v0[1] * t + 0.5 * g * t * t).epsilon(1e-12));
  CHECK(q.x[0][0] == Approx(x0[0] + v0[0] * t).epsilon(1e-12));
}

}  // namespace

TEST_CASE("velocity Verlet: free fall is exact from the first step (a(0) in the first half kick)",
          "[physics][integrator]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  check_fall<2>(backend);
  check_fall<3>(backend);
}
