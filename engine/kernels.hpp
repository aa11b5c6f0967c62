// The hot loops of a step (pair forces in the slots mode, the corrector with the gather, the
// predictor) as free functions over raw arrays, compiled twice: for the baseline x86-64 ISA
// (SSE2) and for AVX2, chosen once at start-up (`parallel.simd`). Both are the same C++ with
// -ffp-contract=off and no FMA, so they give bit-identical results; AVX2's three-operand
// encoding and wider registers only make them faster (measured in docs/performance.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "algorithms/contact_law.hpp"
#include "algorithms/pair_contact.hpp"

namespace grainflow {

// Pair forces of rows [b, e) of the half list (slots mode); see Simulation::forces_slots.
struct SlotForceArgs {
  const double* x;  // positions, x0 y0 x1 y1 ...
  const double* v;
  const double* w;
  const double* r;
  const std::uint32_t* row;
  const std::uint32_t* partner;
  const double* gamma;
  const double* s_old;  // spring history, 2 per slot
  double* force;        // 2 per slot: force on the lower id (+0 when open)
  double* tau_hi;       // torque on the higher id (-0 when open)
  std::uint8_t* active;
  double* pf;           // per particle: L, the sum over its own row
  double* pt;
  SlotWriter out;       // springs, contact state, energy terms
  ContactParams law;
  double dt = 0.0;
  double max_overlap = 0.0;
};

// The integrated state of every particle as flat arrays: position, velocity and the 2nd-5th
// derivatives (2 doubles per particle), angle, spin and its derivatives (1 per particle).
struct StateArrays {
  double* x;
  double* v;
  double* d2;
  double* d3;
  double* d4;
  double* d5;
  double* q;
  double* w;
  double* q2;
  double* q3;
  double* q4;
  double* q5;
};

// Gather, walls, gravity and corrector for particles [b, e); see Simulation::stage_correct.
struct CorrectArgs {
  StateArrays s;
  const std::uint32_t* in_row;
  const std::uint32_t* in_slot;
  const double* slot_f;  // null: no gather (pair-twice mode: p.f already holds U + L)
  const double* slot_t;
  const double* f_wall;
  const double* tau_wall;
  const double* mass;
  const double* inv_mass;
  const double* inv_inertia;
  double* pf;
  double* pt;
  double gx = 0.0, gy = 0.0;
  double dt = 0.0;
  bool gear = true;
};

// Predictor for particles [b, e) and the bounding box of the displacements from x_ref
// (x_ref null: not tracked).
struct PredictArgs {
  StateArrays s;
  const double* x_ref;
  double dt = 0.0;
  bool gear = true;
};

struct Kernels {
  const char* name;
  bool (*slot_forces)(const SlotForceArgs&, std::size_t b, std::size_t e);  // true: an overlap guard tripped
  bool (*correct)(const CorrectArgs&, std::size_t b, std::size_t e);        // true: a non-finite state
  // box = {min dx, max dx, min dy, max dy, max dx^2 + dy^2} of x - x_ref over [b, e)
  void (*predict)(const PredictArgs&, std::size_t b, std::size_t e, double* box);
};

// "auto" (AVX2 when the CPU has it), "avx2" or "sse2". Throws std::runtime_error for "avx2"
// on a CPU without it.
const Kernels& select_kernels(const std::string& simd);
bool cpu_has_avx2();

}  // namespace grainflow
