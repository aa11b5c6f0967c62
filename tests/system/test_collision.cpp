// Two-disk head-on collisions against the analytic restitution and duration of the
// force-clamped linear dashpot, on every backend and for both integrators.
#include <catch2/catch.hpp>

#include "system/analytic.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

struct Collision {
  double restitution, duration, energy_ratio;
};

// Disks of radius 1, mass 1 (density 1/pi) approaching at relative speed 2.
// damping: the ratio zeta, or with per_mass the damping per unit effective mass gamma_n / m_eff.
Collision collide(double damping, const std::string& integrator, double dt_fraction, const std::string& backend,
                  bool per_mass = false) {
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back((per_mass ? "material.damping_per_mass=" : "material.damping=") + std::to_string(damping));
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  ov.push_back("simulation.dt_fraction=" + std::to_string(dt_fraction));
  const Config c = testkit::config(R"(
[particles]
count = 2
[box]
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
[material]
kn = 1000.0
kt = 750.0
friction = 0.5
)",
                                   ov);
  Particles<2> p;
  p.add(Vec<2>(0.0, 0.0), Vec<2>(1.0, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  p.add(Vec<2>(2.5, 0.0), Vec<2>(-1.0, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  const double dt = sim->derived().dt;
  long first = -1, last = -1;
  for (long s = 0; s < 200000; ++s) {
    sim->step();
    const auto& l = sim->pairs();
    bool pushing = false;
    for (std::size_t k = 0; k < l.slots(); ++k) pushing |= l.active[k] && l.fn[k] > 0.0;
    if (pushing) {
      if (first < 0) first = s;
      last = s;
    }
    const auto& x = sim->particles().x;
    if (first >= 0 && (x[1] - x[0]).norm() > 2.2) break;
  }
  const auto& v = sim->particles().v;
  const double ke =
      0.5 * sim->particles().mass[0] * v[0].squaredNorm() + 0.5 * sim->particles().mass[1] * v[1].squaredNorm();
  Collision out;
  out.restitution = (v[1].x() - v[0].x()) / 2.0;
  out.duration = static_cast<double>(last - first + 1) * dt;
  out.energy_ratio = ke / 1.0;
  return out;
}

}  // namespace

TEST_CASE("restitution and duration match the clamped linear dashpot", "[physics][collision]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  const double zeta = GENERATE(0.1, 0.5, 1.0);
  // Fine step: t_c / 1000 (t_c = pi / omega0 for the pair, m_eff = 1/2).
  const Collision c = collide(zeta, integrator, 0.001, backend);
  const double omega0 = std::sqrt(1000.0 / 0.5);
  CAPTURE(backend, integrator, zeta, c.restitution, c.duration);
  CHECK(c.restitution == Approx(analytic::restitution_clamped(zeta)).epsilon(0.01));
  CHECK(c.duration == Approx(analytic::duration_clamped(zeta) / omega0).epsilon(0.02));
}

// material.damping_per_mass (LAMMPS gran/hooke's gamma_n, per unit effective mass): the pair's
// gamma_n = g m_eff is the damping ratio zeta = g m_eff / (2 sqrt(k_n m_eff)) = (g / 2)
// sqrt(m_eff / k_n), so the same clamped-dashpot restitution at that zeta (Schwager & Poschel).
TEST_CASE("damping per unit mass: the restitution of the zeta it makes for the pair", "[physics][collision]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const double zeta = GENERATE(0.1, 0.5, 1.0);
  const double m_eff = 0.5, g = 2.0 * zeta * std::sqrt(1000.0 / m_eff);
  const Collision c = collide(g, "verlet", 0.001, backend, true);
  const double omega0 = std::sqrt(1000.0 / m_eff);
  CAPTURE(backend, zeta, g, c.restitution, c.duration);
  CHECK(c.restitution == Approx(analytic::restitution_clamped(zeta)).epsilon(0.01));
  CHECK(c.duration == Approx(analytic::duration_clamped(zeta) / omega0).epsilon(0.02));
}

TEST_CASE("an undamped collision conserves energy within 1e-3", "[physics][collision]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  // At the default step of each integrator.
  const Collision c = collide(0.0, integrator, integrator == "gear" ? 0.005 : 0.1, backend);
  CAPTURE(backend, integrator, c.energy_ratio);
  CHECK(std::abs(c.energy_ratio - 1.0) < 1e-3);
  CHECK(c.restitution == Approx(1.0).epsilon(1e-3));
}

TEST_CASE("Gear at the paper's t_c/10 gains energy in a critically damped collision", "[physics][collision]") {
  // Documents why the samples do not use Gear at t_c/10 (README "Time step"): the measured
  // restitution is far above exp(-2). If this ever fails, the Gear scheme changed.
  const Collision c = collide(1.0, "gear", 0.1, "serial");
  CAPTURE(c.restitution);
  CHECK(c.restitution > 0.5);
}
