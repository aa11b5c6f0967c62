// Linear spring-dashpot (Kelvin-Voigt) normal force with a Cundall-Strack tangential spring
// and a Coulomb cap. One pure function shared by grain-grain and grain-wall contacts.
#pragma once

#include <cmath>

namespace grainflow {

struct ContactParams {
  double kn = 1000.0;    // normal stiffness
  double kt = 750.0;     // tangential stiffness
  double zeta = 1.0;     // normal damping ratio: gamma_n = 2 zeta sqrt(kn m_eff); 1 = critical
  double gamma_t = 0.0;  // tangential viscous damping coefficient (force per velocity)
  double mu = 0.5;       // Coulomb friction coefficient
};

// Result of one contact in 2D, in scalars (the hot loop's form: no packing, no aliasing).
struct Contact2 {
  double fx, fy;    // force on side i (the lower id, or the grain for a wall contact)
  double ftx, fty;  // its tangential part
  double sx, sy;    // tangential spring elongation after this step
  double fn;        // normal force magnitude (>= 0)
  bool sliding;     // Coulomb cap active
};

// gamma_n = 2 zeta sqrt(kn m_eff): the normal damping coefficient of this pair (callers cache it).
inline double normal_damping(const ContactParams& p, double m_eff) { return 2.0 * p.zeta * std::sqrt(p.kn * m_eff); }

// One contact of side i with side j (a grain, or a wall: r_j = w_j = 0).
// (nx, ny): unit normal pointing from j to i; delta > 0: overlap; (dvx, dvy) = v_i - v_j;
// spin = w_i r_i + w_j r_j, so that the velocity of i's contact point relative to j's is
// dv + spin (n_y, -n_x) (rotation has no normal component); (sox, soy): the spring carried from
// the previous step (any orientation; projected onto the current tangent line here).
__attribute__((always_inline)) inline Contact2 contact_2d(const ContactParams& p, double gamma_n, double nx, double ny, double delta, double dvx,
                           double dvy, double spin, double sox, double soy, double dt) {
  Contact2 o;
  const double vn = dvx * nx + dvy * ny;
  const double fn_raw = p.kn * delta - gamma_n * vn;  // delta grows at -vn
  o.fn = fn_raw > 0.0 ? fn_raw : 0.0;
  const double vtx = dvx + spin * ny - vn * nx;
  const double vty = dvy - spin * nx - vn * ny;
  const double sn = sox * nx + soy * ny;  // rotate the history into the tangent line
  double sx = (sox - sn * nx) + vtx * dt;
  double sy = (soy - sn * ny) + vty * dt;
  double ftx = -p.kt * sx - p.gamma_t * vtx;
  double fty = -p.kt * sy - p.gamma_t * vty;
  const double cap = p.mu * o.fn;
  const double ft2 = ftx * ftx + fty * fty;
  o.sliding = ft2 > cap * cap;
  if (o.sliding) {
    const double scale = cap / std::sqrt(ft2);
    ftx *= scale;
    fty *= scale;
    // Rescale the spring so that it carries the capped force (Cundall-Strack on slip).
    sx = p.kt > 0.0 ? (-ftx - p.gamma_t * vtx) / p.kt : 0.0;
    sy = p.kt > 0.0 ? (-fty - p.gamma_t * vty) / p.kt : 0.0;
  }
  o.sx = sx;
  o.sy = sy;
  o.ftx = ftx;
  o.fty = fty;
  o.fx = o.fn * nx + ftx;
  o.fy = o.fn * ny + fty;
  return o;
}

// n x f_t for the torque: side i (radius r_i) gets -(r_i c), side j gets -(r_j c).
inline double contact_torque_factor(double nx, double ny, const Contact2& c) { return nx * c.fty - ny * c.ftx; }

// Collision time of the undamped linear spring for an effective mass: pi / omega_0.
inline double collision_time(double kn, double m_eff) { return 3.14159265358979323846 / std::sqrt(kn / m_eff); }

}  // namespace grainflow
