// Several materials (issue 16), against formulas, on every backend and both force modes:
// - Hertz-Mindlin, glass on steel: the elastic contact of two bodies of different E and nu
//   lasts 2.868 (m*^2 / (R* E*^2 v))^(1/5) with 1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b
//   (Johnson, Contact Mechanics (1985), 4.2 and 11.4) within 1 %, and rebounds with the
//   harmonic mean of the two restitutions (the stated mixing rule, MercuryDPM's) within 1 %;
// - the linear law: the undamped contact of two stiffnesses lasts pi sqrt(m* / k) with k their
//   harmonic mean, and a [pairs.A.B] table replaces the mixing rule;
// - a material's own density (m = rho pi r^2) and its own wall contact ([pairs.A.bottom]):
//   a disk launched along the floor without spin slides at a = mu g (Coulomb) until it rolls.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/core/errors.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

// Two disks of radius 1, a (glass) at the left and b (steel) at the right, closing at v.
std::unique_ptr<Simulation> pair_of(const std::string& toml, double v, const std::vector<std::string>& ov) {
  const Config c = testkit::config(toml, ov);
  Particles<2> p;
  const double rho_b = c.material.extra.at(0).density > 0 ? c.material.extra[0].density : c.particles.density;
  p.add(Vec<2>(0.0, 0.0), Vec<2>(0.5 * v, 0.0), 0.0, 1.0, c.particles.density, ParticleType::grain, 0);
  p.add(Vec<2>(2.0 + 1e-3, 0.0), Vec<2>(-0.5 * v, 0.0), 0.0, 1.0, rho_b, ParticleType::grain, 1);
  return testkit::simulation(c, std::move(p));
}

struct Impact {
  double contact_time, rebound;
};
Impact collide(Simulation& sim, double v) {
  long touching = 0;
  bool touched = false;
  for (long s = 0; s < 400000; ++s) {
    sim.step();
    const bool now = sim.count_contacts() > 0;
    touching += now;
    touched |= now;
    if (touched && !now) break;
  }
  const auto& p = sim.particles();
  return {static_cast<double>(touching) * sim.derived().dt, (p.v[1].x() - p.v[0].x()) / v};
}

std::vector<std::string> modes(const std::string& backend, const std::string& force_mode) {
  auto ov = testkit::backend_overrides(backend);
  ov.push_back("parallel.force_mode=\"" + force_mode + "\"");
  return ov;
}

// Two disks in free space (no walls, no gravity), Verlet at t_c / 500.
const std::string free_pair = R"(
[simulation]
integrator = "verlet"
dt_fraction = 0.002
[particles]
count = 2
[box]
bottom = false
left = false
right = false
[gravity]
vector = [0.0, 0.0]
)";

const std::string hertz_toml = free_pair + R"(
[material]
law = "hertz"
name = "glass"
youngs_modulus = 10000.0
poisson = 0.3
restitution = 0.9
impact_speed = 10.0
[materials.steel]
youngs_modulus = 50000.0
poisson = 0.25
restitution = 0.5
density = 2.5
)";

const std::string linear_toml = free_pair + R"(
[material]
kn = 1000.0
damping = 0.0
[materials.steel]
kn = 4000.0
density = 0.9
)";

}  // namespace

TEST_CASE("materials: Hertz glass on steel lasts the two-body Hertz time and mixes the restitutions",
          "[physics][materials]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string mode = GENERATE("slots", "pair-twice");
  const double ea = 1e4, na = 0.3, eb = 5e4, nb = 0.25;
  const double es = 1.0 / ((1 - na * na) / ea + (1 - nb * nb) / eb);
  const double ma = 1.0, mb = 2.5 * 3.141592653589793;  // rho pi r^2, r = 1 (glass: rho = 1/pi)
  const double m_eff = ma * mb / (ma + mb), r_eff = 0.5;
  for (double v : {0.1, 1.0, 10.0}) {
    const double t_hertz = 2.868 * std::pow(m_eff * m_eff / (r_eff * es * es * v), 0.2);
    {
      auto sim = pair_of(hertz_toml, v, [&] {
        auto ov = modes(backend, mode);
        ov.push_back("material.restitution=1.0");
        ov.push_back("materials.steel.restitution=1.0");
        return ov;
      }());
      CHECK(sim->particles().mass[1] == Approx(mb).epsilon(1e-12));
      const Impact i = collide(*sim, v);
      INFO(backend << " " << mode << ": v = " << v << ": contact " << i.contact_time << " (Hertz " << t_hertz << ")");
      CHECK(i.contact_time == Approx(t_hertz).epsilon(0.01));
      CHECK(i.rebound == Approx(1.0).epsilon(0.01));
    }
    auto sim = pair_of(hertz_toml, v, modes(backend, mode));
    const Impact i = collide(*sim, v);
    const double e_mix = 2.0 / (1.0 / 0.9 + 1.0 / 0.5);
    INFO(backend << " " << mode << ": v = " << v << ": rebound " << i.rebound << " (mixed e " << e_mix << ")");
    CHECK(i.rebound == Approx(e_mix).epsilon(0.01));
  }
}

TEST_CASE("materials: linear stiffnesses mix as the harmonic mean; a [pairs] table replaces the rule",
          "[physics][materials]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string mode = GENERATE("slots", "pair-twice");
  const double ma = 1.0, mb = 0.9 * 3.141592653589793, m_eff = ma * mb / (ma + mb);
  const double k_mix = 2.0 / (1.0 / 1000.0 + 1.0 / 4000.0);  // 1600
  {
    auto sim = pair_of(linear_toml, 1.0, modes(backend, mode));
    const Impact i = collide(*sim, 1.0);
    const double t = 3.141592653589793 * std::sqrt(m_eff / k_mix);
    INFO(backend << " " << mode << ": contact " << i.contact_time << " (pi sqrt(m*/k) = " << t << ")");
    CHECK(i.contact_time == Approx(t).epsilon(0.005));
    CHECK(i.rebound == Approx(1.0).epsilon(0.005));
  }
  {
    auto ov = modes(backend, mode);
    ov.push_back("pairs.grain.steel.kn=9000.0");
    auto sim = pair_of(linear_toml, 1.0, ov);
    const Impact i = collide(*sim, 1.0);
    const double t = 3.141592653589793 * std::sqrt(m_eff / 9000.0);
    INFO(backend << " " << mode << ": contact " << i.contact_time << " (pi sqrt(m*/9000) = " << t << ")");
    CHECK(i.contact_time == Approx(t).epsilon(0.005));
  }
}

TEST_CASE("materials: a material's own wall contact: sliding on the floor at mu g", "[physics][materials]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  // Two disks far apart, launched along the floor at v0 = 1 without spin: a glass one (the
  // floor's friction 0.5) and a steel one ([pairs.steel.bottom] friction = 0.1). A disk slides
  // at a = mu g until v = (2/3) v0 (rolling, I = m r^2 / 2), at t = v0 / (3 mu g).
  auto ov = testkit::backend_overrides(backend);
  const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
dt_fraction = 0.01
[particles]
count = 2
[box]
width = 100.0
left = false
right = false
[material]
friction = 0.5
[walls]
friction = 0.5
[materials.steel]
density = 2.0
[pairs.steel.bottom]
friction = 0.1
)",
                                   ov);
  const double g = 1.0, kn = c.material.wall.kn;
  Particles<2> p;
  for (int k = 0; k < 2; ++k) {
    const double rho = k ? 2.0 : c.particles.density;
    const double m = rho * 3.141592653589793;
    p.add(Vec<2>(10.0 + 50.0 * k, 1.0 - m * g / kn), Vec<2>(1.0, 0.0), 0.0, 1.0, rho, ParticleType::grain,
          static_cast<std::uint8_t>(k));
  }
  auto sim = testkit::simulation(c, std::move(p));
  const double dt = sim->derived().dt;
  // Let the normal contact settle (a few contact times), then time the slide over 0.4 s (the
  // glass disk rolls from t = 2/3).
  testkit::run(*sim, static_cast<long>(0.1 / dt));
  const double v_glass = sim->particles().v[0].x(), v_steel = sim->particles().v[1].x();
  const long steps = static_cast<long>(0.4 / dt);
  testkit::run(*sim, steps);
  const double t = static_cast<double>(steps) * dt;
  const double a_glass = (v_glass - sim->particles().v[0].x()) / t;
  const double a_steel = (v_steel - sim->particles().v[1].x()) / t;
  INFO(backend << ": deceleration glass " << a_glass << " (mu g = 0.5), steel " << a_steel << " (0.1)");
  CHECK(a_glass == Approx(0.5 * g).epsilon(0.01));
  CHECK(a_steel == Approx(0.1 * g).epsilon(0.01));
}

TEST_CASE("materials: the configuration names each bad material input", "[materials][config]") {
  auto fails = [](const std::string& toml, const std::vector<std::string>& ov, const std::string& part) {
    try {
      testkit::config(toml, ov);
      FAIL("accepted: " << toml);
    } catch (const InputError& e) {
      INFO(e.what());
      CHECK(std::string(e.what()).find(part) != std::string::npos);
    }
  };
  const std::string base = "[particles]\ncount = 4\n[materials.steel]\nkn = 2000.0\n";
  fails(base, {"particles.intruder_material=\"stel\""},
        "key 'particles.intruder_material' = \"stel\": no such material (did you mean steel?)");
  fails(base, {"material.mixing=\"none\""},
        "key 'material.mixing' = \"none\": materials 'grain' and 'steel' have no pair law: add [pairs.grain.steel]");
  fails(base + "[pairs.grain.stone]\nkn = 1.0\n", {},
        "key 'pairs.grain.stone' = [pairs.grain.stone]: no such material");
  fails(base + "[pairs.steel.steel]\nkn = 1.0\n", {}, "a material with itself");
  fails(base + "[pairs.grain.steel]\nkn = 1.0\n[pairs.steel.grain]\nkn = 2.0\n", {}, "given twice");
  fails(base + "[materials.bottom]\nkn = 1.0\n", {}, "is a wall's name");
  fails(base + "[materials.iron]\nlaw = \"hertz\"\n", {}, "key 'materials.iron.law' = \"hertz\": every grain contact");
  fails(base, {"materials.steel.density=-1.0"}, "key 'materials.steel.density' = -1: must be > 0");
  fails(base, {"materials.steel.kn=-1.0"}, "key 'materials.steel.kn' = -1: must be > 0");
  fails(base + "[pairs.steel.back]\nfriction = 0.1\n", {}, "the back and front walls exist in 3D only");
  fails(base + "[pairs.steel.walls]\nfrction = 0.1\n", {}, "key 'pairs.steel.walls.frction' = 0.1: unknown key");
  // mixing = none is satisfied by a table for every pair
  const Config ok = testkit::config(base + "[pairs.grain.steel]\nkn = 1500.0\n", {"material.mixing=\"none\""});
  CHECK(ok.material.pair(0, 1).kn == 1500.0);
  CHECK(ok.material.pair(1, 0).kn == 1500.0);
  CHECK(ok.material.pair(1, 1).kn == 2000.0);
}

TEST_CASE("materials: the written configuration reads back to the same tables", "[materials][config]") {
  const Config c = testkit::config(R"(
[particles]
count = 4
intruder_factor = 2.0
intruder_material = "steel"
[material]
law = "hertz"
name = "glass"
youngs_modulus = 1e4
[materials.steel]
youngs_modulus = 5e4
poisson = 0.2
density = 2.5
[pairs.glass.steel]
friction = 0.3
[pairs.steel.walls]
restitution = 0.8
[pairs.steel.bottom]
friction = 0.1
)");
  const Config again = parse_config(config_to_toml(c), "again.toml", {});
  REQUIRE(again.material.count() == 2);
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      const ContactParams p = c.material.pair(a, b), q = again.material.pair(a, b);
      CAPTURE(a, b);
      CHECK(p.youngs_modulus == q.youngs_modulus);
      CHECK(p.poisson == q.poisson);
      CHECK(p.restitution == q.restitution);
      CHECK(p.mu == q.mu);
    }
  for (std::size_t w = 0; w < 4; ++w) {
    CHECK(c.material.wall_params(w, 1).restitution == again.material.wall_params(w, 1).restitution);
    CHECK(c.material.wall_params(w, 1).mu == again.material.wall_params(w, 1).mu);
  }
  CHECK(again.material.wall_params(0, 1).mu == 0.1);
  CHECK(again.material.wall_params(2, 1).restitution == 0.8);
  CHECK(again.material.pair(0, 1).mu == 0.3);
  CHECK(again.particles.intruder_material == "steel");
  // A wall of its own law reads back with it and its keys.
  const Config w = testkit::config("[particles]\ncount = 4\n[walls.bottom]\nlaw = \"hertz\"\nyoungs_modulus = 3e4\n");
  const Config w2 = parse_config(config_to_toml(w), "again.toml", {});
  CHECK(w2.material.wall_law(0) == LawKind::hertz);
  CHECK(w2.material.wall_law(1) == LawKind::linear);
  CHECK(w2.material.wall_params(0).youngs_modulus == 3e4);
  // Hertz mixing: the pair's one-material E and nu reproduce the two-body E* and G*.
  const double es = 1.0 / ((1 - 0.3 * 0.3) / 1e4 + (1 - 0.2 * 0.2) / 5e4);
  const double gs = 1.0 / (2 * (2 - 0.3) * (1 + 0.3) / 1e4 + 2 * (2 - 0.2) * (1 + 0.2) / 5e4);
  const ContactParams m = c.material.pair(0, 1);
  CHECK(m.youngs_modulus / (2 * (1 - m.poisson * m.poisson)) == Approx(es).epsilon(1e-12));
  CHECK(m.youngs_modulus / (4 * (2 - m.poisson) * (1 + m.poisson)) == Approx(gs).epsilon(1e-12));
}

TEST_CASE("materials: the intruder's material and density; a particle file's material column", "[materials][config]") {
  const Config c = testkit::config(R"(
[particles]
count = 20
intruder_factor = 2.0
intruder_material = "steel"
[materials.steel]
density = 3.0
)");
  const Particles<2> p = make_particles(c);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const bool intruder = p.type[i] == ParticleType::intruder;
    CHECK(p.material[i] == (intruder ? 1 : 0));
    const double rho = intruder ? 3.0 : c.particles.density;
    CHECK(p.mass[i] == Approx(rho * 3.141592653589793 * p.radius[i] * p.radius[i]).epsilon(1e-14));
  }
  const Particles<2> f = read_particle_csv_text_d<2>("x,y,radius,material\n1,1,1,grain\n4,1,1,steel\n", "m.csv",
                                                     c.particles.density, &c.material);
  CHECK(f.material[0] == 0);
  CHECK(f.material[1] == 1);
  try {
    read_particle_csv_text_d<2>("x,y,radius,material\n1,1,1,iron\n", "m.csv", c.particles.density, &c.material);
    FAIL("an unknown material was accepted");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()) ==
          "m.csv:2: column 'material' has bad value 'iron' (the configuration's materials: grain, steel)");
  }
}

TEST_CASE("a wall of its own law: a Hertz floor under linear grains", "[physics][materials][walls]") {
  // A disk (m = 1, r = 1) dropped on a floor with [walls.bottom] law = "hertz": the elastic
  // contact lasts the Hertz time of a sphere on a half-space of the same material,
  // 2.868 (m^2 / (r E*^2 v))^(1/5) with E* = E / (2 (1 - nu^2)) (Johnson 11.4), and rebounds
  // with the requested e whatever the speed, while the grain pairs keep the linear law.
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const double E = 1e4, nu = 0.3, es = E / (2.0 * (1.0 - nu * nu));
  for (double v : {0.1, 1.0}) {
    for (double e : {1.0, 0.5}) {
      auto ov = testkit::backend_overrides(backend);
      ov.push_back("walls.bottom.restitution=" + std::to_string(e));
      const Config c = testkit::config(R"(
[simulation]
integrator = "verlet"
dt_fraction = 0.002
[particles]
count = 1
[box]
left = false
right = false
[gravity]
vector = [0.0, 0.0]
[walls.bottom]
law = "hertz"
youngs_modulus = 10000.0
poisson = 0.3
impact_speed = 10.0
)",
                                       ov);
      REQUIRE(c.material.wall_law(0) == LawKind::hertz);
      REQUIRE(c.material.wall_law(2) == LawKind::linear);
      Particles<2> p;
      p.add(Vec<2>(5.0, 1.0 + 1e-3), Vec<2>(0.0, -v), 0.0, 1.0, c.particles.density, ParticleType::grain);
      auto sim = testkit::simulation(c, std::move(p));
      CHECK(sim->describe().find("bottom wall law=hertz") != std::string::npos);
      long touching = 0;
      bool touched = false;
      for (long s = 0; s < 400000; ++s) {
        sim->step();
        const bool now = sim->observe().wall_contacts > 0;
        touching += now;
        touched |= now;
        if (touched && !now) break;
      }
      const double t_hertz = 2.868 * std::pow(1.0 / (1.0 * es * es * v), 0.2);
      const double t = static_cast<double>(touching) * sim->derived().dt;
      const double rebound = sim->particles().v[0].y() / v;
      INFO(backend << ": v = " << v << ", e = " << e << ": contact " << t << " (Hertz " << t_hertz << "), rebound "
                   << rebound);
      CHECK(rebound == Approx(e).epsilon(0.01));
      if (e == 1.0) CHECK(t == Approx(t_hertz).epsilon(0.01));
    }
  }
}
