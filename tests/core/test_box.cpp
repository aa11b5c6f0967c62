// The shaken box: wall position, velocity and acceleration follow y = A sin(omega t).
#include <catch2/catch.hpp>

#include "testkit.hpp"

using namespace grainflow;

TEST_CASE("shaking from Gamma and a period in steps matches the formula", "[box]") {
  const Config c = testkit::config(R"(
[particles]
count = 20
[simulation]
dt = 0.001
[shaking]
gamma = 1.2
period_steps = 2500
)");
  auto sim = testkit::simulation(c);
  const double T = 2500 * 0.001, w = 2 * M_PI / T, A = 1.2 * 1.0 / (w * w);
  const auto& d = sim->derived();
  CHECK(d.period == Approx(T));
  CHECK(d.omega == Approx(w));
  CHECK(d.amplitude == Approx(A));
  CHECK(d.gamma == Approx(1.2));
  const Box<2>& b = sim->box();
  for (double t : {0.0, 0.3, 1.1, 2.0, 7.77}) {
    CHECK(b.floor_y(t) == Approx(A * std::sin(w * t)).margin(1e-14));
    CHECK(b.shaking.velocity(t) == Approx(A * w * std::cos(w * t)).margin(1e-14));
    CHECK(b.shaking.acceleration(t) == Approx(-A * w * w * std::sin(w * t)).margin(1e-14));
    for (int wall = 0; wall < wall_count<2>; ++wall) {
      CHECK(b.wall(wall, t).velocity.y() == Approx(A * w * std::cos(w * t)).margin(1e-14));
    }
    CHECK(b.wall(wall_top, t).point.y() == Approx(c.box.height + A * std::sin(w * t)));
  }
  // The peak acceleration is Gamma g.
  CHECK(std::abs(b.shaking.acceleration(T / 4)) == Approx(1.2));
  // Stepping advances the walls on the analytic curve.
  testkit::run(*sim, 777);
  CHECK(sim->observe().floor_y == Approx(A * std::sin(w * 0.777)).margin(1e-12));
}

TEST_CASE("an amplitude and a period in time units, started from rest", "[box]") {
  const Config c = testkit::config(R"(
[particles]
count = 20
[shaking]
amplitude = 0.5
period = 4.0
start_time = 1.0
start_phase = 0.75
)");
  auto sim = testkit::simulation(c);
  const Box<2>& b = sim->box();
  const double w = 2 * M_PI / 4.0;
  CHECK(sim->derived().gamma == Approx(0.5 * w * w / 1.0));
  CHECK(b.floor_y(0.5) == 0.0);
  CHECK(b.shaking.velocity(0.5) == 0.0);
  for (double t : {1.0, 1.5, 2.0, 3.3}) {
    const double tau = t - 1.0;
    CHECK(b.floor_y(t) == Approx(0.5 * (1 - std::cos(w * tau))).margin(1e-14));
    CHECK(b.shaking.velocity(t) == Approx(0.5 * w * std::sin(w * tau)).margin(1e-14));
    CHECK(b.shaking.acceleration(t) == Approx(0.5 * w * w * std::cos(w * tau)).margin(1e-14));
  }
  CHECK(b.shaking.velocity(1.0) == Approx(0.0).margin(1e-15));  // no kick at the start
}
