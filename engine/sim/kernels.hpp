// The hot loops of a step as free functions over raw arrays, compiled twice: for the baseline
// x86-64 ISA (SSE2) and for AVX2 (the packed pair kernel a third time, with its candidate test
// in AVX-512), chosen once at start-up (`parallel.simd`). All are the same
// C++ with -ffp-contract=off and no FMA, so they give bit-identical results; AVX2's
// three-operand encoding and wider registers only make them faster (docs/performance.md).
//
// Two families: the state kernels (predict, correct: they know the integrator and the
// dimension) and the contact kernels (pair forces in both force modes, wall forces: they know
// the law and the dimension; see contact_model.hpp). Arrays are flat: D doubles per particle
// for vectors, rot_dofs<D> for spins, the law's strides for history and pair constants.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "engine/core/vec.hpp"

namespace grainflow {

struct ContactParams;  // algorithms/laws/linear_spring.hpp: every law's parameters

// What a force loop keeps of a candidate slot besides its force: the new history, the contact
// state and, when the energy budget is on (bud_dn non-null), the terms of the budget.
template <int D>
struct SlotOutputs {
  double* h_new;  // history_stride per slot (slots mode: the same array as h_old, in place)
  // The contact state: fn and ft2 read by the frames only (null without them: not kept), sliding
  // by the observers and the energy budget; each null when no one reads it after this step (a
  // fused step without the budget), then not written.
  double* fn;
  double* ft2;
  std::uint8_t* sliding;
  double* bud_dn = nullptr;
  double* bud_ds = nullptr;
  double* bud_ft = nullptr;     // D per slot
  double* bud_n = nullptr;      // D per slot
  double* bud_delta = nullptr;  // the overlap (the lever arms are r - delta/2)
  double* bud_dr = nullptr;     // a rolling law's dissipation (null for the others)
  double* force = nullptr;      // pair-twice mode with outputs: D per slot, the force on the lower id
};

// Pair forces of rows [b, e) of the half list (slots mode).
template <int D>
struct SlotForceArgs {
  const double* x;  // positions, D per particle
  const double* v;
  const double* w;  // spins, rot_dofs<D> per particle
  const double* r;
  const std::uint32_t* row;
  const std::uint32_t* partner;
  const double* constants;  // the law's pair constants, constant_stride per slot
  const double* h_old;      // the law's history, history_stride per slot (updated in place)
  double* force;            // D per slot: force on the lower id (+0 when open)
  double* tau_hi;           // rot_dofs per slot: torque on the higher id (-0 when open)
  // Direct sums (non-null: one block over every row, in ascending order): U per particle, the
  // higher id's sum (D and rot_dofs doubles, from +0), added to at once instead of kept per slot
  // for the gather. Rows in ascending order add each particle's terms in ascending lower id,
  // the gather's order, and an open slot's -0 changes no sum, so the bits are the gather's;
  // tau_hi is then not written, and force only when non-null: on a step whose contacts a frame
  // reads (the scalar kernel's; memory: 48 B per slot in 3D, 400 B per sphere, when no frame).
  double* u_f = nullptr;
  double* u_t = nullptr;
  // Tiled direct sums (several threads; see SimulationT::stage_forces): a call's rows [b, e) are
  // one tile, and U is summed directly for the partners inside it. A candidate whose partner is
  // at or beyond e crosses into a later tile: cross_forces evaluated it before (one per cross
  // index, in slot order within the tile: results at cross_f / cross_tlo / cross_thi, from
  // cross_at on for this call), and the row only adds its stored force and torque to L. The
  // partner's tile starts its U from those crossings (ascending lower id, all below its rows).
  // Null cross_f: one tile, no crossing.
  double* cross_f = nullptr;    // D per cross index: force on the lower id (+0 when open)
  double* cross_tlo = nullptr;  // rot_dofs: torque on the lower id (+0 when open)
  double* cross_thi = nullptr;  // rot_dofs: torque on the higher id (-0 when open)
  std::size_t cross_at = 0;
  // cross_forces: the cross index c names slot cross_slot[c] of row cross_row[c].
  const std::uint32_t* cross_slot = nullptr;
  const std::uint32_t* cross_row = nullptr;
  std::uint8_t* active;
  double* pf;  // per particle: L, the sum over its own row
  double* pt;
  SlotOutputs<D> out;
  double dt = 0.0;
  double max_overlap = 0.0;
  const std::uint8_t* material = nullptr;  // per particle (several materials only)
  int materials = 1;                       // the law's table is materials x materials
};

// The paper's pair-twice mode: rows [b, e) of the full adjacency, each contact evaluated by
// both of its particles; contact flags from the detect stage.
template <int D>
struct PairTwiceArgs {
  const double* x;
  const double* v;
  const double* w;
  const double* r;
  const std::uint32_t* adj_row;
  const std::uint32_t* adj_partner;
  const std::uint32_t* adj_slot;
  const std::uint8_t* active;
  const double* constants;
  const double* h_old;
  double* pf;  // U + L per particle
  double* pt;
  SlotOutputs<D> out;
  double dt = 0.0;
  const std::uint8_t* material = nullptr;
  int materials = 1;
};

// Wall forces of the candidates [b, e) (ids[c], or c itself when ids is null).
template <int D>
struct WallForceArgs {
  static constexpr int max = 2 * D;
  const double* x;
  const double* v;
  const double* w;
  const double* r;
  const std::uint32_t* ids;
  // Per candidate c: bit w set for each wall it may touch before its list is rebuilt (null:
  // every enabled wall). A wall without its bit has a zero spring and no contact with the grain
  // (SimulationT::update_wall_list), so skipping it changes no result.
  const std::uint8_t* near = nullptr;
  int walls = 0;         // enabled walls
  int wall_id[2 * D]{};  // their ids
  double point[2 * D][D]{};
  double normal[2 * D][D]{};
  double velocity[2 * D][D]{};
  // Per (candidate c, wall id), 2 D walls per candidate (c: the index in ids, or the particle):
  const double* constants;          // the law's wall constants, constant_stride each
  double* history;                  // history_stride each
  double* f_wall;                   // D per particle
  double* tau_wall;                 // rot_dofs per particle
  double* power;                    // per particle: F_wall . v_wall
  double* contact_force = nullptr;  // null, or D per (candidate, wall id): each wall's force (outputs)
  std::uint8_t* active;             // per particle: bit w = touching wall w
  // Energy budget (null: off): per (candidate, wall id).
  double* bud_dn = nullptr;
  double* bud_ds = nullptr;
  double* bud_ft = nullptr;         // D each
  double* bud_delta = nullptr;      // the overlap
  double* bud_dr = nullptr;         // a rolling law's dissipation
  std::uint8_t* sliding = nullptr;  // per particle: bit w = sliding on wall w
  double dt = 0.0;
  double max_overlap = 0.0;
  std::uint64_t* escaped;                  // (particle << 8 | wall) of an escaped grain, kept at the lowest
  const std::uint8_t* material = nullptr;  // per particle (several materials only)
  int materials = 1;                       // the wall table is (wall id, material)
  // Walls of different laws only: each wall id's LawKind and the strides of the slots.
  std::uint8_t law_of_wall[2 * D]{};
  std::size_t constant_stride = 0, history_stride = 0;
};
// wall_forces returns these bits.
enum WallGuard : int { wall_guard_overlap = 2, wall_guard_escape = 4 };

// The integrated state of every particle as flat arrays: position, velocity and the 2nd-5th
// derivatives (D doubles per particle), angle, spin and its derivatives (rot_dofs each).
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

// Gather, walls, gravity and corrector for particles [b, e).
template <int D>
struct CorrectArgs {
  StateArrays s;
  const std::uint32_t* in_row;
  const std::uint32_t* in_slot;
  const double* slot_f;  // null: no gather (pair-twice mode: p.f already holds U + L)
  const double* slot_t;
  const double* u_f = nullptr;  // or U per particle, summed by the forces (SlotForceArgs::u_f)
  const double* u_t = nullptr;
  const double* f_wall;
  const double* tau_wall;
  const double* mass;
  const double* inv_mass;
  const double* inv_inertia;
  double* pf;
  double* pt;
  double g[D]{};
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

// Per-dimension number of doubles of the displacement bounding box:
// {min d_0, max d_0, ..., min d_{D-1}, max d_{D-1}, max |d|^2}.
template <int D>
inline constexpr int displacement_box_size = 2 * D + 1;

template <int D>
struct StateKernels {
  const char* name;
  bool (*correct)(const CorrectArgs<D>&, std::size_t b, std::size_t e);  // true: a non-finite state
  void (*predict)(const PredictArgs&, std::size_t b, std::size_t e, double* box);
  // 3D: the orientations q (4 per particle) of [b, e) turned by the spins w (3 per particle)
  // over dt (null in 2D, where the angle is integrated with the spin).
  void (*orient)(double* q, const double* w, std::size_t b, std::size_t e, double dt);
};

// The law's parameters are a table: grain pairs by (material i, material j), walls by (wall id,
// material); with one material, one entry per pair kind and wall. Index [1]: several materials.
template <class Law, int D>
struct ContactKernels {
  bool (*slot_forces[2])(const SlotForceArgs<D>&, const typename Law::Params* pairs, std::size_t b, std::size_t e);
  // The cross slots [b, e) of a tiled step (SlotForceArgs::cross_slot), before the tiles' rows.
  bool (*cross_forces[2])(const SlotForceArgs<D>&, const typename Law::Params* pairs, std::size_t b, std::size_t e);
  void (*pair_twice[2])(const PairTwiceArgs<D>&, const typename Law::Params* pairs, std::size_t b, std::size_t e);
  int (*wall_forces[2])(const WallForceArgs<D>&, const typename Law::Params* walls, std::size_t b, std::size_t e);
  int (*wall_forces_mixed[2])(const WallForceArgs<D>&, const ContactParams* walls, std::size_t b, std::size_t e);
};

// The kernels' instruction set: baseline x86-64, AVX2, or AVX2 with the AVX-512 candidate test
// of the packed pair kernel (engine/sim/kernels_packed.hpp; the other loops stay AVX2). All
// three give the same bits.
enum class Isa { sse2, avx2, avx512 };
const char* isa_name(Isa isa);  // "sse2", "avx2", "avx512"
// parallel.simd: "auto" (the most this CPU has), "avx512", "avx2" or "sse2". Throws
// std::runtime_error for a level this CPU (or build) does not have.
Isa choose_isa(const std::string& simd);
bool cpu_has_avx2();
bool cpu_has_avx512();  // AVX-512 F, VL, BW and DQ

template <int D>
const StateKernels<D>& state_kernels(Isa isa);

}  // namespace grainflow
