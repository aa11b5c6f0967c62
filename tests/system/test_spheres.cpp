// 3D spheres (issue 17) against formulas, on every backend: rolling and sliding down an incline
// (a = 5/7 g sin(theta) below tan(theta) = 7/2 mu, g (sin - mu cos) above it), an oblique
// impact with spin on a floor (the sliding-regime impulses; in both regimes the angular
// momentum about the contact point), conservation of linear and angular momentum (spin
// included) of a free frictional cluster, the orientation quaternion of a spinning sphere
// against the exact rotation, and the volume fraction of a poured bed (random loose to random
// close packing). Sources: Goldstein, Classical Mechanics, ch. 5 (rolling sphere: I = 2/5 m r^2);
// Brilliantov & Poschel, Kinetic Theory of Granular Gases (2004), ch. 3 (impact impulses);
// Scott & Kilgour, J. Phys. D 2, 863 (1969) and Onoda & Liniger, PRL 64, 2727 (1990) for random
// close (0.64) and loose (0.55-0.58) packing.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>  // cross products

#include "engine/core/box.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

using V3 = Vec<3>;
const double unit_mass_density = 3.0 / (4.0 * M_PI);  // a sphere of radius 1 has mass 1

std::unique_ptr<SimulationT<3>> sphere_sim(const Config& c, Particles<3> p) {
  return std::make_unique<SimulationT<3>>(c, std::move(p));
}
std::unique_ptr<SimulationT<3>> sphere_sim(const Config& c) { return testkit::simulation_d<3>(c); }
using testkit::run;

struct Motion {
  double accel, slip;  // slip: |v + omega_z r| / v at the end (rolling to +x spins about -z)
};

// One sphere on a floor under gravity tilted by theta in the x-y plane; side walls off.
Motion incline(double theta_deg, double mu, const std::string& backend, const std::string& integrator) {
  const double th = theta_deg * M_PI / 180.0;
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("gravity.vector=[" + std::to_string(std::sin(th)) + "," + std::to_string(-std::cos(th)) + ",0]");
  ov.push_back("walls.friction=" + std::to_string(mu));
  ov.push_back("simulation.integrator=\"" + integrator + "\"");
  const Config c = testkit::config(R"(
[simulation]
dimension = 3
[particles]
count = 1
density = 0.238732414637843
[box]
width = 1000.0
depth = 20.0
left = false
right = false
back = false
front = false
)",
                                   ov);
  Particles<3> p;
  const double r = 1.0;
  const double sink = std::cos(th) / c.material.wall.kn;  // static overlap of a unit mass
  p.add(V3(10.0, r - sink, 10.0), V3::Zero(), Eigen::Vector3d::Zero(), r, c.particles.density, ParticleType::grain);
  auto sim = sphere_sim(c, std::move(p));
  const double dt = sim->derived().dt;
  const long settle = static_cast<long>(1.0 / dt), span = static_cast<long>(10.0 / dt);
  run(*sim, settle);
  const double v0 = sim->particles().v[0].x();
  run(*sim, span);
  const double v1 = sim->particles().v[0].x(), w1 = sim->particles().w[0].z();
  const double T = static_cast<double>(span) * dt;
  return {(v1 - v0) / T, std::abs(v1 + w1 * r) / std::abs(v1)};
}

}  // namespace

TEST_CASE("3D: a sphere rolls without slipping at 5/7 g sin(theta) below tan(theta) = 7/2 mu", "[physics][spheres]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  const double theta = GENERATE(20.0, 60.0);  // tan 20 = 0.36, tan 60 = 1.73 < 1.75 (mu = 0.5)
  const Motion m = incline(theta, 0.5, backend, integrator);
  const double want = 5.0 / 7.0 * std::sin(theta * M_PI / 180.0);
  std::printf("[incline] %s/%s %.0f deg: a = %.6f, 5/7 g sin = %.6f (%+.4f %%), slip %.2e\n", backend.c_str(),
              integrator.c_str(), theta, m.accel, want, 100.0 * (m.accel / want - 1.0), m.slip);
  CAPTURE(backend, integrator, theta, m.accel, m.slip);
  CHECK(m.accel == Approx(5.0 / 7.0 * std::sin(theta * M_PI / 180.0)).epsilon(0.005));
  CHECK(m.slip < 0.005);
}

TEST_CASE("3D: a sphere slides at g (sin - mu cos) above tan(theta) = 7/2 mu", "[physics][spheres]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const std::string integrator = GENERATE("gear", "verlet");
  const double theta = 65.0, mu = 0.5;  // tan 65 = 2.14 > 1.75
  const double th = theta * M_PI / 180.0;
  const Motion m = incline(theta, mu, backend, integrator);
  const double want = std::sin(th) - mu * std::cos(th);
  std::printf("[incline] %s/%s %.0f deg: a = %.6f, g (sin - mu cos) = %.6f (%+.4f %%), slip %.2f\n", backend.c_str(),
              integrator.c_str(), theta, m.accel, want, 100.0 * (m.accel / want - 1.0), m.slip);
  CAPTURE(backend, integrator, m.accel, m.slip);
  CHECK(m.accel == Approx(std::sin(th) - mu * std::cos(th)).epsilon(0.005));
  CHECK(m.slip > 0.05);
}

namespace {

struct Impact {
  V3 dv, dw, v0, w0, v1, w1;
  long contact_steps, stuck_steps;  // steps in contact, and of those not at the Coulomb cap
};

// A unit sphere hits the floor (no gravity) with velocity v0 and spin w0. The floor is stiff
// (k_n = 10^5: the overlap, 0.3 % of the radius at unit speed, is the lever arm's error) and
// lightly damped (zeta = 0.2: the normal force starts near zero, so the tangential spring is at
// the Coulomb cap from the first step; with zeta = 1 the dashpot's force at first touch is
// largest while the spring is still loading, and the impulse ratio falls 6 % short of mu).
Impact impact(const V3& v0, const V3& w0, double mu, const std::string& backend) {
  std::vector<std::string> ov = testkit::backend_overrides(backend);
  ov.push_back("walls.friction=" + std::to_string(mu));
  ov.push_back("walls.kn=1e5");
  ov.push_back("walls.kt=7.5e4");
  ov.push_back("walls.damping=0.2");
  const Config c = testkit::config(R"(
[simulation]
dimension = 3
integrator = "verlet"
dt_fraction = 0.01
[particles]
count = 1
density = 0.238732414637843
[box]
width = 100.0
depth = 100.0
left = false
right = false
back = false
front = false
[gravity]
vector = [0.0, 0.0, 0.0]
)",
                                   ov);
  Particles<3> p;
  p.add(V3(50.0, 1.05, 50.0), v0, w0, 1.0, c.particles.density, ParticleType::grain);
  auto sim = sphere_sim(c, std::move(p));
  long steps = 0, in_contact = 0, stuck = 0;
  while (steps < 1000000) {
    sim->step();
    ++steps;
    const Observables o = sim->observe();
    if (o.wall_contacts > 0) {
      ++in_contact;
      if (o.sliding == 0) ++stuck;
    } else if (in_contact) {
      break;
    }
  }
  REQUIRE(in_contact > 50);
  const auto& q = sim->particles();
  return {q.v[0] - v0, q.w[0] - w0, v0, w0, q.v[0], q.w[0], in_contact, stuck};
}

}  // namespace

TEST_CASE("3D: an oblique impact with spin: the sliding impulses and the contact-point angular momentum",
          "[physics][spheres]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  const double r = 1.0, m = 1.0, I = 0.4 * m * r * r;
  const V3 rc(0.0, -r, 0.0);  // centre to the contact point (to first order in the overlap)
  SECTION("sliding throughout (mu = 0.1): dv_t = -mu J_n / m along the slip, dw = rc x J_t / I") {
    const V3 v0(1.0, -1.0, 0.6), w0(0.5, -0.3, 2.0);
    const Impact k = impact(v0, w0, 0.1, backend);
    const double jn = m * k.dv.y();  // the normal impulse
    REQUIRE(jn > 0.0);
    // The contact point's velocity v + w x rc, its tangential part sets the slip direction.
    V3 u0 = v0 + w0.cross(rc);
    u0.y() = 0.0;
    const V3 dir = u0.normalized();
    const V3 jt(m * k.dv.x(), 0.0, m * k.dv.z());
    CAPTURE(backend, jn, jt.x(), jt.z(), dir.x(), dir.z());
    CHECK(jt.norm() == Approx(0.1 * jn).epsilon(0.005));
    CHECK(jt.dot(dir) == Approx(-jt.norm()).epsilon(1e-6));  // against the slip
    const V3 dw_expect = rc.cross(jt) / I;
    for (int c = 0; c < 3; ++c) CHECK(k.dw[c] == Approx(dw_expect[c]).margin(0.005 * dw_expect.norm()));
  }
  SECTION("sticking (mu = 2): the angular momentum about the contact point, I w + m rc' x v, is kept") {
    // rc' = the contact point seen from the centre: a tangential impulse J at rc changes
    // m v by J and I w by rc x J, so I w - m rc x v does not change (the normal impulse is
    // along rc and has no moment), to the overlap's share of the lever arm.
    const V3 v0(0.4, -1.0, -0.2), w0(-0.7, 0.2, 0.9);
    const Impact k = impact(v0, w0, 2.0, backend);
    const V3 l0 = I * k.w0 - m * rc.cross(V3(k.v0.x(), 0.0, k.v0.z()));
    const V3 l1 = I * k.w1 - m * rc.cross(V3(k.v1.x(), 0.0, k.v1.z()));
    CAPTURE(backend, l0.x(), l0.z(), l1.x(), l1.z());
    // The lever arm is r - delta, not r: kept to O(delta / r) = 3e-3 (unit speed, k_n = 10^5).
    CHECK((l1 - l0).norm() < 5e-3 * l0.norm());
    CHECK(l0.y() == Approx(l1.y()).margin(1e-12));  // spin about the normal: no torque
    // The tangential velocity changed (the contact held) and the contact point slips less.
    V3 u0 = k.v0 + k.w0.cross(rc), u1 = k.v1 + k.w1.cross(rc);
    u0.y() = u1.y() = 0.0;
    CHECK(u1.norm() < u0.norm());
  }
}

namespace {

// A dense polydisperse frictional cluster in free space (no walls, no gravity), random
// velocities and spins.
std::unique_ptr<SimulationT<3>> free_cluster(const std::string& backend) {
  auto ov = testkit::backend_overrides(backend);
  const Config c = testkit::config(R"(
[simulation]
dimension = 3
integrator = "verlet"
[particles]
count = 300
polydispersity = 0.2
layout = "random"
gap = 0.0
intruder_factor = 2.0
seed = 11
velocity_spread = 0.1
[box]
width = 14.0
depth = 14.0
bottom = false
left = false
right = false
back = false
front = false
[gravity]
vector = [0.0, 0.0, 0.0]
[material]
friction = 0.5
damping = 0.3
)",
                                   ov);
  auto sim = sphere_sim(c);
  auto& pm = sim->particles_mut();
  V3 centre = V3::Zero();
  for (std::size_t i = 0; i < pm.size(); ++i) centre += pm.x[i] / static_cast<double>(pm.size());
  for (std::size_t i = 0; i < pm.size(); ++i) {
    const double k = static_cast<double>(i);
    pm.v[i] -= 0.3 * (pm.x[i] - centre);  // the cluster collapses onto its centre: many contacts
    pm.w[i] = Eigen::Vector3d(0.5 * std::sin(1.7 * k), 0.4 * std::cos(0.9 * k), 0.3 * std::sin(2.3 * k + 1.0));
  }
  return sim;
}

}  // namespace

TEST_CASE("3D: linear and angular momentum (spin included) of a free frictional cluster to 1e-12",
          "[physics][spheres][conservation]") {
  const std::string backend = GENERATE(Catch::Generators::from_range(testkit::backends()));
  auto sim = free_cluster(backend);
  auto totals = [&](V3& p, V3& l, double& pscale, double& lscale) {
    const auto& q = sim->particles();
    p = l = V3::Zero();
    pscale = lscale = 0.0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      p += q.mass[i] * q.v[i];
      l += q.mass[i] * q.x[i].cross(q.v[i]) + q.inertia[i] * q.w[i];
      pscale += q.mass[i] * q.v[i].norm();
      lscale += q.mass[i] * q.x[i].norm() * q.v[i].norm() + q.inertia[i] * q.w[i].norm();
    }
  };
  V3 p0, l0, p1, l1;
  double ps, ls, ps1, ls1;
  totals(p0, l0, ps, ls);
  std::size_t contacts = 0;
  for (int k = 0; k < 50; ++k) {
    run(*sim, 40);
    contacts += sim->count_contacts();
  }
  totals(p1, l1, ps1, ls1);
  CAPTURE(backend, contacts, (p1 - p0).norm() / ps, (l1 - l0).norm() / ls);
  REQUIRE(contacts > 500);
  CHECK((p1 - p0).norm() < 1e-12 * ps);
  CHECK((l1 - l0).norm() < 1e-12 * ls);
}

namespace {
// One sphere in a box without walls or gravity: it keeps its spin.
Config free_sphere_config() {
  return testkit::config(R"(
[simulation]
dimension = 3
integrator = "verlet"
[particles]
count = 1
[box]
width = 10.0
depth = 10.0
bottom = false
left = false
right = false
back = false
front = false
[gravity]
vector = [0.0, 0.0, 0.0]
)");
}
}  // namespace

TEST_CASE("3D: the orientation of a spinning sphere stays a unit quaternion and follows exp(w t / 2)",
          "[physics][spheres]") {
  const Config c = free_sphere_config();
  Particles<3> p;
  const Eigen::Vector3d w(0.3, -0.2, 0.5);
  p.add(V3(5, 5, 5), V3::Zero(), w, 1.0, c.particles.density, ParticleType::grain);
  auto sim = sphere_sim(c, std::move(p));
  const long steps = 100000;
  double worst_norm = 0.0;
  for (long s = 0; s < steps; ++s) {
    sim->step();
    const auto& q = sim->particles().orientation[0];
    worst_norm = std::max(worst_norm, std::abs(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1));
  }
  const double t = static_cast<double>(steps) * sim->derived().dt, wn = w.norm();
  const auto& q = sim->particles().orientation[0];
  const double e[4] = {std::cos(0.5 * wn * t), std::sin(0.5 * wn * t) * w.x() / wn, std::sin(0.5 * wn * t) * w.y() / wn,
                       std::sin(0.5 * wn * t) * w.z() / wn};
  CAPTURE(worst_norm, t, q[0], e[0]);
  CHECK(worst_norm < 1e-12);
  for (int k = 0; k < 4; ++k) CHECK(q[static_cast<std::size_t>(k)] == Approx(e[k]).margin(1e-9));
}

// The rotation per step uses Taylor polynomials of cos h and sin(h)/h for half-angles h <= 1/16
// and std::cos / std::sin above (engine/sim/simulation.cpp, advance_orientation): either side of
// that switch the orientation after 2000 steps is the exact rotation exp(w t / 2) to 1e-12.
TEST_CASE("3D: fast spins either side of the polynomial's range rotate the orientation exactly", "[physics][spheres]") {
  const double h = GENERATE(0.001, 0.0624, 0.0626, 0.2);
  const Config c = free_sphere_config();
  Particles<3> probe;
  probe.add(V3(5, 5, 5), V3::Zero(), V3::Zero(), 1.0, c.particles.density, ParticleType::grain);
  const double dt = sphere_sim(c, std::move(probe))->derived().dt;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.2, 0.5).normalized();
  const Eigen::Vector3d w = axis * (2.0 * h / dt);  // half-angle h per step
  Particles<3> p;
  p.add(V3(5, 5, 5), V3::Zero(), w, 1.0, c.particles.density, ParticleType::grain);
  auto sim = sphere_sim(c, std::move(p));
  const long steps = 2000;
  for (long s = 0; s < steps; ++s) sim->step();
  const auto& q = sim->particles().orientation[0];
  const double a = static_cast<double>(steps) * h;  // the half-angle turned in all
  const double e[4] = {std::cos(a), std::sin(a) * axis.x(), std::sin(a) * axis.y(), std::sin(a) * axis.z()};
  CAPTURE(h, dt, q[0], e[0]);
  for (int k = 0; k < 4; ++k) CHECK(q[static_cast<std::size_t>(k)] == Approx(e[k]).margin(1e-12));
}

TEST_CASE("3D: one state hash for every backend, thread count and detector", "[spheres][parallel]") {
  const char* bed = R"(
[simulation]
dimension = 3
integrator = "verlet"
steps = 400
[particles]
count = 400
polydispersity = 0.1
layout = "random"
seed = 5
intruder_factor = 2.5
velocity_spread = 0.2
[box]
width = 12.0
depth = 10.0
height = 60.0
[shaking]
gamma = 1.5
period = 5.0
)";
  auto hash = [&](std::vector<std::string> ov) {
    auto sim = sphere_sim(testkit::config(bed, ov));
    run(*sim, 400);
    REQUIRE(sim->count_contacts() > 0);
    return sim->state_hash();
  };
  const std::uint64_t ref = hash({});
  std::printf("[3D hash] serial, cells: %016llx\n", static_cast<unsigned long long>(ref));
  for (const std::string& b : testkit::backends())
    for (int threads : {1, 2, 4})
      for (const char* det : {"cells", "verlet-list", "all-pairs"}) {
        if (b == "serial" && threads > 1) continue;
        auto ov = testkit::backend_overrides(b, threads);
        ov.push_back(std::string("simulation.detector=\"") + det + "\"");
        CAPTURE(b, threads, det);
        CHECK(hash(ov) == ref);
      }
}

TEST_CASE("3D: spheres poured into a box settle between random loose and random close packing",
          "[physics][spheres][packing]") {
  // The pour of samples/pour_3d.toml on a smaller box (12 x 12 diameters, 1500 spheres): a loose
  // jittered lattice falls and settles. The volume fraction is measured away from the walls
  // (2 diameters from every wall, the floor and the surface h95) by counting the points of a
  // grid of spacing r/4 that lie inside a sphere (rounding error ~1e-3 for ~10^5 points).
  const Config c = testkit::config(R"(
[simulation]
dimension = 3
integrator = "verlet"
[particles]
count = 1500
polydispersity = 0.1
density = 0.238732414637843
layout = "random"
gap = 0.1
seed = 1
velocity_spread = 0.1
[material]
friction = 0.3
[walls]
friction = 0.3
[box]
width = 24.0
depth = 24.0
height = 120.0
)");
  auto sim = sphere_sim(c);
  const double dt = sim->derived().dt;
  run(*sim, static_cast<long>(60.0 / dt));
  const auto& p = sim->particles();
  const Observables o = sim->observe();
  CAPTURE(o.kinetic);
  REQUIRE(o.kinetic < 1e-2 * static_cast<double>(p.size()) * 1e-2);  // at rest: |v| ~ 1e-2 or less
  std::vector<double> ys(p.x.size());
  for (std::size_t i = 0; i < p.size(); ++i) ys[i] = p.x[i].y();
  std::nth_element(ys.begin(), ys.begin() + static_cast<long>(0.95 * static_cast<double>(ys.size())), ys.end());
  const double h95 = ys[static_cast<std::size_t>(0.95 * static_cast<double>(ys.size()))];
  const double margin = 4.0, g = 0.25, cell = 2.4;
  const V3 lo(margin, margin, margin), hi(24.0 - margin, h95 - margin, 24.0 - margin);
  REQUIRE(hi.y() > lo.y() + 8.0);
  // Spheres binned in cells of 2.4 (> the largest diameter) for the point test.
  const int nx = 11, ny = static_cast<int>(h95 / cell) + 3, nz = 11;
  std::vector<std::vector<std::uint32_t>> bins(static_cast<std::size_t>(nx * ny * nz));
  auto bin_of = [&](const V3& x, int& i, int& j, int& k) {
    i = std::clamp(static_cast<int>(x.x() / cell), 0, nx - 1);
    j = std::clamp(static_cast<int>(x.y() / cell), 0, ny - 1);
    k = std::clamp(static_cast<int>(x.z() / cell), 0, nz - 1);
  };
  for (std::size_t s = 0; s < p.size(); ++s) {
    int i, j, k;
    bin_of(p.x[s], i, j, k);
    bins[static_cast<std::size_t>((k * ny + j) * nx + i)].push_back(static_cast<std::uint32_t>(s));
  }
  long in = 0, all = 0;
  for (double x = lo.x() + 0.5 * g; x < hi.x(); x += g)
    for (double y = lo.y() + 0.5 * g; y < hi.y(); y += g)
      for (double z = lo.z() + 0.5 * g; z < hi.z(); z += g) {
        const V3 pt(x, y, z);
        int i, j, k;
        bin_of(pt, i, j, k);
        bool hit = false;
        for (int dk = -1; dk <= 1 && !hit; ++dk)
          for (int dj = -1; dj <= 1 && !hit; ++dj)
            for (int di = -1; di <= 1 && !hit; ++di) {
              const int a = i + di, b = j + dj, cc = k + dk;
              if (a < 0 || b < 0 || cc < 0 || a >= nx || b >= ny || cc >= nz) continue;
              for (std::uint32_t s : bins[static_cast<std::size_t>((cc * ny + b) * nx + a)])
                if ((p.x[s] - pt).squaredNorm() < p.radius[s] * p.radius[s]) {
                  hit = true;
                  break;
                }
            }
        in += hit;
        ++all;
      }
  const double phi = static_cast<double>(in) / static_cast<double>(all);
  std::printf("[packing] 1500 spheres, mu = 0.3: volume fraction %.4f away from the walls (%ld points, h95 %.2f)\n",
              phi, all, h95);
  CAPTURE(phi, all, h95);
  CHECK(phi > 0.58);
  CHECK(phi < 0.64);
}
