// The contact of one grain pair in 2D from raw arrays, shared by both force modes (and so the
// same arithmetic whichever evaluates it).
#pragma once

#include <cstddef>
#include <cstdint>

#include "algorithms/contact_law.hpp"
#include "engine/particles.hpp"

namespace grainflow {

// Raw views of the arrays the pair kernel reads (restrict: the slot arrays it writes alias none).
struct PairInputs {
  const double* __restrict x;  // x0, y0, x1, y1, ...
  const double* __restrict v;
  const double* __restrict w;
  const double* __restrict r;
  PairInputs(const double* x_, const double* v_, const double* w_, const double* r_) : x(x_), v(v_), w(w_), r(r_) {}
  explicit PairInputs(const Particles<2>& p)
      : x(reinterpret_cast<const double*>(p.x.data())), v(reinterpret_cast<const double*>(p.v.data())),
        w(p.w.data()), r(p.radius.data()) {}
};

struct PairResult {
  Contact2 c;
  double nx, ny;          // unit normal, hi to lo
  double delta;           // overlap
  double tau_lo, tau_hi;  // torques on the two sides
};

// Contact of the pair (lo, hi), lo < hi, at separation (dx, dy) = x_lo - x_hi, |d| = dist. Both
// force modes call this with the same arguments, so action and reaction are bit-for-bit opposite.
__attribute__((always_inline)) inline PairResult pair_contact(const PairInputs& in, const ContactParams& law, double gamma_n, std::size_t lo,
                               std::size_t hi, double dx, double dy, double dist, double sox, double soy, double dt) {
  PairResult e;
  const double inv = 1.0 / dist;
  e.nx = dx * inv;
  e.ny = dy * inv;
  const double rl = in.r[lo], rh = in.r[hi];
  e.delta = (rl + rh) - dist;
  const double dvx = in.v[2 * lo] - in.v[2 * hi], dvy = in.v[2 * lo + 1] - in.v[2 * hi + 1];
  const double spin = in.w[lo] * rl + in.w[hi] * rh;
  e.c = contact_2d(law, gamma_n, e.nx, e.ny, e.delta, dvx, dvy, spin, sox, soy, dt);
  const double t = contact_torque_factor(e.nx, e.ny, e.c);
  e.tau_lo = -(rl * t);
  e.tau_hi = -(rh * t);
  return e;
}

// What a force loop keeps of a candidate slot: its spring, contact state and, when the energy
// budget is on (bud_dn non-null), the terms of Simulation::accumulate_budget. Shared by the
// slots kernel and the pair-twice loop, so both book a contact alike.
struct SlotWriter {
  double* s_new;  // 2 per slot
  double* fn;
  double* ft2;
  std::uint8_t* sliding;
  double* bud_dn = nullptr;
  double* bud_ds = nullptr;
  double* bud_ft = nullptr;  // 2 per slot
  double* bud_n = nullptr;   // 2 per slot
  double kn = 0.0, kt = 0.0;

  // Not in contact: the spring is gone (energy budget: all of it dissipated).
  __attribute__((always_inline)) void open(std::size_t k, double sox, double soy) const {
    s_new[2 * k] = 0.0;
    s_new[2 * k + 1] = 0.0;
    if (bud_dn) {
      bud_dn[k] = 0.0;
      bud_ft[2 * k] = 0.0;
      bud_ft[2 * k + 1] = 0.0;
      bud_ds[k] = -0.5 * kt * (sox * sox + soy * soy);
    }
  }
  __attribute__((always_inline)) void contact(std::size_t k, const PairResult& e, double sox, double soy) const {
    s_new[2 * k] = e.c.sx;
    s_new[2 * k + 1] = e.c.sy;
    sliding[k] = e.c.sliding;
    fn[k] = e.c.fn;
    ft2[k] = e.c.ftx * e.c.ftx + e.c.fty * e.c.fty;
    if (bud_dn) {
      bud_dn[k] = e.c.fn - kn * e.delta;
      bud_ft[2 * k] = e.c.ftx;
      bud_ft[2 * k + 1] = e.c.fty;
      bud_n[2 * k] = e.nx;
      bud_n[2 * k + 1] = e.ny;
      bud_ds[k] = 0.5 * kt * ((e.c.sx * e.c.sx + e.c.sy * e.c.sy) - (sox * sox + soy * soy));
    }
  }
};

}  // namespace grainflow
