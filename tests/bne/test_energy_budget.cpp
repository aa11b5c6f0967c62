// The energy budget of the Brazil-nut set-up closes: the work done by the shaken walls on the
// grains equals the change of kinetic + potential + elastic energy plus what the contacts
// dissipated (normal damping, tangential damping, Coulomb sliding), to 1 % of the wall work,
// at every traced step. Two small cases isolate the two halves of the accounting: a grain
// landing on a resting floor (wall contacts only) and a head-on collision of two grains in
// free space (grain-grain contacts only).
//
// The residuals are printed (run the executable with -s, or ctest -V) so that they can be
// reported; the tolerance is not a fit to them.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "testkit.hpp"

using namespace grainflow;

namespace {

// The sample's material and shaking (samples/brazil_nut.toml) on a small bed: 300 grains in a
// box 30 wide (15 diameters), velocity Verlet at dt = t_c / 10, 3000 settling steps.
const char* shaken_bed = R"(
[simulation]
integrator = "verlet"
dt_fraction = 0.1
energy_budget = true
max_overlap = 0.95
trace_every = 25
[particles]
count = 300
radius = 1.0
polydispersity = 0.05
density = 0.3183098861837907
layout = "lattice"
gap = 0.05
seed = 42
intruder_factor = 3.0
[material]
kn = 1000.0
kt = 750.0
damping = 1.0
friction = 0.5
[walls]
friction = 0.5
[box]
width = 30.0
height = 150.0
[shaking]
gamma = 1.5
period = 16.684174136625568
start_steps = 3000
start_phase = 0.75
[neighbours]
skin = 0.3
)";

double mechanical(const Observables& o) { return o.kinetic + o.potential + o.elastic; }
double dissipated(const Observables& o) {
  return o.energy.normal_damping + o.energy.tangential_damping + o.energy.sliding + o.energy.rolling;
}

}  // namespace

TEST_CASE("energy budget of a shaken bed closes to 1% of the wall work", "[bne][energy]") {
  const std::string friction = GENERATE("0.5", "0");
  // The sample's law, and with rolling resistance (EPSD, mu_r = 0.1: the pair and wall couples'
  // rolling dissipation must be in the budget too).
  // "walls+materials": linear grain pairs, a Hertz floor and EPSD side walls (each wall its own
  // law: the mixed-law wall loop), and a steel intruder (several materials).
  // "lammps-conventions": the linear law with LAMMPS's radius lever arms, its walls' velocity at
  // t + dt and its damping per unit mass (the budget must follow the arms the forces use).
  const std::string law = GENERATE("linear", "linear-epsd", "walls+materials", "lammps-conventions");
  std::vector<std::string> ov = {"walls.friction=" + friction};
  if (law == "walls+materials") {
    for (const char* side : {"left", "right"})
      for (const std::string& kv : {std::string("law=\"linear-epsd\""), std::string("rolling_friction=0.1")})
        ov.push_back(std::string("walls.") + side + "." + kv);
    for (const char* kv : {"law=\"hertz\"", "youngs_modulus=8000.0", "restitution=0.5", "impact_speed=2.0"})
      ov.push_back(std::string("walls.bottom.") + kv);
    ov.push_back("walls.bottom.friction=" + friction);
    for (const char* kv :
         {"materials.steel.kn=2000.0", "materials.steel.density=0.6", "particles.intruder_material=\"steel\""})
      ov.push_back(kv);
  } else if (law == "lammps-conventions") {
    for (const char* kv :
         {"material.lever_arm=\"radius\"", "shaking.wall_velocity=\"end_of_step\"", "material.damping=0",
          "material.damping_per_mass=60.0", "walls.damping=0", "walls.damping_per_mass=40.0"})
      ov.push_back(kv);
  } else {
    ov.push_back("material.law=\"" + law + "\"");
    if (law != "linear") ov.push_back("material.rolling_friction=0.1");
  }
  const Config c = testkit::config(shaken_bed, ov);
  auto sim = testkit::simulation(c);
  const long every = c.simulation.trace_every;
  const long settle = c.shaking.start_steps;
  const long per_cycle = std::lround(sim->derived().period / sim->derived().dt);
  const long cycles = 3;

  // Settling: no wall work yet (the box rests), so the dissipation must equal the loss of
  // mechanical energy.
  const Observables o0 = sim->observe();
  testkit::run(*sim, settle);
  const Observables os = sim->observe();
  const double loss = mechanical(o0) - mechanical(os);
  REQUIRE(std::fabs(os.energy.wall_work) < 1e-9 * loss);  // the box starts moving at this step
  const double settle_residual = loss - dissipated(os);
  std::printf(
      "[energy budget, %s, wall friction %s] settling: mechanical energy lost %.6g, dissipated %.6g, "
      "residual %.4g (%.3g %% of the loss)\n",
      law.c_str(), friction.c_str(), loss, dissipated(os), settle_residual, 100.0 * settle_residual / loss);
  CHECK(loss > 0.0);
  CHECK(std::fabs(settle_residual) < 0.01 * loss);

  // Shaking: from the settled state, at every traced step, W - (dE + D) against W. The first
  // quarter cycle is skipped: the box starts from rest at the bottom of its stroke, so W starts
  // at zero and the ratio is meaningless until the walls have done real work (a quarter cycle
  // later the box moves at its top speed A omega).
  double worst = 0.0, worst_at = 0.0, final_ratio = 0.0;
  long checked = 0, failed = 0;
  for (long s = every; s <= cycles * per_cycle; s += every) {
    testkit::run(*sim, every);
    const Observables o = sim->observe();
    const double w = o.energy.wall_work - os.energy.wall_work;
    const double de = mechanical(o) - mechanical(os);
    const double d = dissipated(o) - dissipated(os);
    const double residual = w - (de + d);
    const double cyc = static_cast<double>(s) / static_cast<double>(per_cycle);
    if (cyc < 0.25) continue;
    REQUIRE(w > 0.0);
    const double ratio = residual / w;
    ++checked;
    if (std::fabs(ratio) >= 0.01) ++failed;
    if (std::fabs(ratio) > std::fabs(worst)) {
      worst = ratio;
      worst_at = cyc;
    }
    final_ratio = ratio;
  }
  std::printf(
      "[energy budget, %s, wall friction %s] shaking %ld cycles: worst residual %.4g %% of the wall work "
      "(at cycle %.2f), final %.4g %%, %ld of %ld traced steps at or above 1 %%, rolling dissipation %.4g\n",
      law.c_str(), friction.c_str(), cycles, 100.0 * worst, worst_at, 100.0 * final_ratio, failed, checked,
      sim->observe().energy.rolling);
  CAPTURE(law, friction, worst, worst_at, final_ratio, failed, checked);
  CHECK(checked > 0);
  CHECK(failed == 0);
}

TEST_CASE("a grain landing on a resting floor: wall-contact dissipation is in the budget", "[bne][energy]") {
  // One grain (mass 1) thrown sideways from 4 radii above a resting floor with the sample's
  // wall law: it lands, bounces (restitution ~0.14), slides until friction has made it roll,
  // and then rolls on. Everything it loses is dissipated in the wall contact. The tolerances
  // are the head-on test's below: at t_c / 10 velocity Verlet itself loses about
  // (omega_0 dt)^2 / 6 = 1.6 % of the impact energy where the force switches on and off, which
  // no bookkeeping of the dashpot counts (1.13 % here since the first half kick uses the start
  // forces; 0.56 % before, when the grain met the floor at another phase of the step), hence 3 %
  // there and 1 % at t_c / 50.
  const std::string fraction = GENERATE("0.1", "0.02");
  const double tolerance = fraction == "0.1" ? 0.03 : 0.01;
  Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
energy_budget = true
[particles]
count = 1
density = 0.3183098861837907
[material]
kn = 1000.0
kt = 750.0
damping = 1.0
friction = 0.5
[box]
width = 20.0
height = 20.0
)",
                             {"simulation.dt_fraction=" + fraction});
  Particles<2> p;
  p.add(Vec<2>(10.0, 5.0), Vec<2>(0.5, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  const Observables o0 = sim->observe();
  testkit::run(*sim, std::lround(20.0 / sim->derived().dt));  // 3000 steps at t_c / 10
  const Observables o1 = sim->observe();
  const double loss = mechanical(o0) - mechanical(o1);
  const double residual = loss - dissipated(o1);
  std::printf(
      "[energy budget] grain on the floor: lost %.6g, dissipated %.6g (normal %.6g, tangential %.6g, "
      "sliding %.6g), residual %.4g %%\n",
      loss, dissipated(o1), o1.energy.normal_damping, o1.energy.tangential_damping, o1.energy.sliding,
      100.0 * residual / loss);
  CAPTURE(fraction, loss, o1.energy.normal_damping, o1.energy.sliding, residual);
  REQUIRE(o1.wall_contacts == 1);  // resting on the floor, rolling
  CHECK(std::fabs(residual) < tolerance * loss);
}

TEST_CASE("a head-on collision in free space: the counted damping is the energy lost", "[bne][energy]") {
  // Two unit-mass grains approach at relative speed 2 with the sample's law (critical damping)
  // and no gravity or walls. After the collision, the kinetic energy lost must be what normal
  // damping counted. At the sample's step, t_c / 10, velocity Verlet itself is off by about
  // (omega_0 dt)^2 / 6 of the collision energy where the force switches on and off (the
  // first and last step of a contact; 1.6 % here): that energy is really lost by the
  // integrator, not by the dashpot, and no bookkeeping of the dashpot can count it; hence
  // 3 % there and 1 % at t_c / 50, where that error is 0.07 %.
  const std::string fraction = GENERATE("0.1", "0.02");
  const double tolerance = fraction == "0.1" ? 0.03 : 0.01;
  Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
energy_budget = true
detector = "all-pairs"
[particles]
count = 2
density = 0.3183098861837907
[material]
kn = 1000.0
kt = 750.0
damping = 1.0
friction = 0.5
[box]
width = 20.0
height = 20.0
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
)",
                             {"simulation.dt_fraction=" + fraction});
  Particles<2> p;
  p.add(Vec<2>(8.9, 10.0), Vec<2>(1.0, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  p.add(Vec<2>(11.1, 10.0), Vec<2>(-1.0, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  const Observables o0 = sim->observe();
  testkit::run(*sim, std::lround(1.0 / sim->derived().dt));  // one time unit; contact lasts ~0.06
  const Observables o1 = sim->observe();
  REQUIRE(o1.contacts == 0);  // separated again
  const double loss = mechanical(o0) - mechanical(o1);
  const double residual = loss - dissipated(o1);
  const double e = std::fabs(sim->particles().v[1].x() - sim->particles().v[0].x()) / 2.0;
  std::printf(
      "[energy budget] head-on collision at dt = %s t_c: restitution %.4f, lost %.6g, counted %.6g, "
      "residual %.4g %%\n",
      fraction.c_str(), e, loss, dissipated(o1), 100.0 * residual / loss);
  CAPTURE(fraction, e, loss, o1.energy.normal_damping, residual);
  CHECK(std::fabs(residual) < tolerance * loss);
}

TEST_CASE("rolling resistance: a rolling grain's loss is the budget's rolling dissipation", "[bne][energy]") {
  // A disk rolling on a resting floor with a rolling-resistance law decelerates and stops
  // (tests/system/test_rolling.cpp checks the distance against 3 v0^2 / (4 mu_r g)); all of its
  // kinetic energy goes into the rolling couple's dissipation (its couple's work less the EPSD
  // spring's stored energy, which the elastic energy holds), a little into the contact's normal
  // and tangential damping. The mechanical energy lost must equal the booked dissipation.
  const std::string law = GENERATE("linear-rolling", "linear-epsd");
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("material.law=\"" + law + "\"");
  Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
energy_budget = true
[particles]
count = 1
[box]
width = 100.0
height = 10.0
[material]
kn = 1000.0
friction = 0.5
rolling_friction = 0.2
)",
                             ov);
  Particles<2> p;
  const double r = 0.5, v0 = 0.5;
  p.add(Vec<2>(5.0, r), Vec<2>(v0, 0.0), -v0 / r, r, c.particles.density, ParticleType::grain);
  auto sim = testkit::simulation(c, std::move(p));
  testkit::run(*sim, 200);  // the landing's transient (the disk starts at the floor's height)
  const Observables o0 = sim->observe();
  long s = 0;
  while (s < 400000 && (s < 100 || std::abs(sim->particles().v[0].x()) > 1e-4)) {
    sim->step();
    ++s;
  }
  testkit::run(*sim, 2000);  // at rest
  const Observables o1 = sim->observe();
  const double loss = mechanical(o0) - mechanical(o1);
  const double d = dissipated(o1) - dissipated(o0);
  const double rolling = o1.energy.rolling - o0.energy.rolling;
  std::printf("[energy budget] %s rolling to rest (%s): lost %.6g, dissipated %.6g (rolling %.6g), residual %.4g %%\n",
              law.c_str(), backend.c_str(), loss, d, rolling, 100.0 * (loss - d) / loss);
  CAPTURE(law, backend, loss, d, rolling);
  REQUIRE(loss > 0.0);
  CHECK(std::fabs(loss - d) < 0.01 * loss);
  CHECK(rolling > 0.8 * loss);
}

TEST_CASE("3D: the energy budget of a shaken box of spheres closes to 1% of the wall work", "[bne][energy]") {
  // 600 spheres in a 16 x 12 box (samples/brazil_nut_3d.toml's material), 500 settling steps,
  // then 2 cycles of period 5: at every traced step after the first quarter cycle,
  // W - (dE + D) against W, as the 2D test above.
  Config c = testkit::config(R"(
[simulation]
dimension = 3
integrator = "verlet"
energy_budget = true
max_overlap = 0.95
[particles]
count = 600
polydispersity = 0.05
density = 0.238732414637843
layout = "random"
seed = 2
intruder_factor = 2.5
[material]
friction = 0.5
[walls]
friction = 0.5
[box]
width = 16.0
depth = 12.0
height = 40.0
[shaking]
gamma = 1.5
period = 5.0
start_steps = 500
start_phase = 0.75
[gravity]
vector = [0.0, -1.0, 0.0]
)");
  auto simp = testkit::simulation_d<3>(c);
  SimulationT<3>& sim = *simp;
  testkit::run(sim, 500);
  const Observables os = sim.observe();
  const long per_cycle = std::lround(sim.derived().period / sim.derived().dt);
  double worst = 0.0;
  long checked = 0;
  for (long s = 25; s <= 2 * per_cycle; s += 25) {
    testkit::run(sim, 25);
    const Observables o = sim.observe();
    const double w = o.energy.wall_work - os.energy.wall_work;
    const double residual = w - ((mechanical(o) - mechanical(os)) + (dissipated(o) - dissipated(os)));
    if (static_cast<double>(s) / static_cast<double>(per_cycle) < 0.25) continue;
    REQUIRE(w > 0.0);
    ++checked;
    worst = std::max(worst, std::fabs(residual / w));
  }
  std::printf("[energy budget, 3D] shaking 2 cycles: worst residual %.4g %% of the wall work (%ld traced steps)\n",
              100.0 * worst, checked);
  CHECK(checked > 10);
  CHECK(worst < 0.01);
}
