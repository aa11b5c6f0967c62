// One Gear predictor-corrector step and one velocity Verlet step of a single component against
// values computed by hand from the schemes' definitions (no force law):
//   Gear (Allen & Tildesley 1987, appendix E; Gear 1966), six values in the scaled form
//   r_k = x^(k) dt^k / k!: predictor r_k <- sum_{l>=k} C(l,k) r_l; corrector
//   r_k <- r_k + c_k (a_new - a_pred) dt^2 / 2 with c = (3/16, 251/360, 1, 11/18, 1/6, 1/60).
//   Velocity Verlet: v += a dt/2, x += v dt; then v += a_new dt/2.
#include <catch2/catch.hpp>

#include "algorithms/integrators/integrators.hpp"

using namespace grainflow;

TEST_CASE("Gear: one predict + correct step of one component against the scaled-form formulas", "[integrator][unit]") {
  const double dt = 0.1;
  double x = 1.0, v = 0.5, a = 0.1, b = 0.0, c = 0.0, e = 0.0;
  const GearFactors g(dt);
  gear_predict_one(x, v, a, b, c, e, g);
  // Predictor with b = c = e = 0: x + v dt + a dt^2/2, v + a dt, a.
  CHECK(x == Approx(1.0 + 0.05 + 0.1 * 0.005).epsilon(1e-15));
  CHECK(v == Approx(0.5 + 0.01).epsilon(1e-15));
  CHECK(a == Approx(0.1).epsilon(1e-15));
  const double a_new = 0.3;
  gear_correct_one(x, v, a, b, c, e, a_new, g);
  const double delta = (a_new - 0.1) * dt * dt / 2.0;  // the correction of r_2
  CHECK(x == Approx(1.0505 + 3.0 / 16.0 * delta).epsilon(1e-14));
  CHECK(v == Approx(0.51 + 251.0 / 360.0 * delta / dt).epsilon(1e-14));
  CHECK(a == Approx(a_new).epsilon(1e-15));
  CHECK(b == Approx(11.0 / 18.0 * delta * 6.0 / (dt * dt * dt)).epsilon(1e-13));
  CHECK(c == Approx(1.0 / 6.0 * delta * 24.0 / (dt * dt * dt * dt)).epsilon(1e-13));
  CHECK(e == Approx(1.0 / 60.0 * delta * 120.0 / (dt * dt * dt * dt * dt)).epsilon(1e-13));
}

TEST_CASE("Gear: the flat predictor equals the per-component one", "[integrator][unit]") {
  const GearFactors g(0.01);
  double x[2] = {1.0, -2.0}, v[2] = {0.3, 0.1}, a[2] = {-1.0, 0.5}, b[2] = {2.0, 0.0}, c[2] = {0.1, -3.0},
         e[2] = {4.0, 1.0};
  double x1 = x[1], v1 = v[1], a1 = a[1], b1 = b[1], c1 = c[1], e1 = e[1];
  gear_predict_flat(x, v, a, b, c, e, 2, g);
  gear_predict_one(x1, v1, a1, b1, c1, e1, g);
  CHECK(x[1] == x1);
  CHECK(v[1] == v1);
  CHECK(a[1] == a1);
  CHECK(b[1] == b1);
  CHECK(c[1] == c1);
}

TEST_CASE("Gear: a constant acceleration is integrated exactly (correction zero)", "[integrator][unit]") {
  const double dt = 0.05;
  const GearFactors g(dt);
  double x = 0.0, v = 1.0, a = -2.0, b = 0.0, c = 0.0, e = 0.0;
  for (int k = 0; k < 30; ++k) {
    gear_predict_one(x, v, a, b, c, e, g);
    gear_correct_one(x, v, a, b, c, e, -2.0, g);
  }
  const double t = 30 * dt;
  CHECK(x == Approx(t - t * t).epsilon(1e-13));
  CHECK(v == Approx(1.0 - 2.0 * t).epsilon(1e-13));
}

TEST_CASE("velocity Verlet: one step against the half kick, drift, half kick", "[integrator][unit]") {
  const double dt = 0.1;
  double x = 1.0, v = 0.5, a = 0.1;
  verlet_predict_flat(&x, &v, &a, 1, dt);
  CHECK(v == Approx(0.505).epsilon(1e-15));
  CHECK(x == Approx(1.0505).epsilon(1e-15));
  verlet_correct_one(v, a, 0.3, 0.5 * dt);
  CHECK(a == 0.3);
  CHECK(v == Approx(0.52).epsilon(1e-15));
}

TEST_CASE("integrator registry: names and default steps", "[integrator][unit]") {
  CHECK(std::string(to_string(IntegratorKind::gear)) == "gear");
  CHECK(std::string(to_string(IntegratorKind::verlet)) == "verlet");
  CHECK(integrator_info(IntegratorKind::gear).default_dt_fraction == 0.005);
  CHECK(integrator_info(IntegratorKind::verlet).default_dt_fraction == 0.1);
}
