// The contact law as the engine holds it: a type-erased ContactModel<D> made from the
// registry's run-time choice (material.law), owning the law's parameters for grain-grain and
// grain-wall contacts and its compiled loops. Everything the engine asks of a law (history
// and constant layout, pair constants at rebuild, contact time for the time step, stored
// energy for the observables) goes through here; the hot loops are called once per block.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "algorithms/laws/registry.hpp"
#include "engine/sim/kernels.hpp"
#include "engine/sim/options.hpp"

namespace grainflow {

template <int D>
class ContactModel {
 public:
  virtual ~ContactModel() = default;
  virtual const char* name() const = 0;
  virtual std::size_t history_stride() const = 0;   // doubles per contact
  virtual std::size_t constant_stride() const = 0;  // doubles per pair (or grain-wall)
  virtual int materials() const = 0;                // grain materials (their table is materials^2)
  // who: grain_pair (a and b: the two grains' materials), or a wall id (a: the grain's
  // material; each (wall, material) has its own parameters).
  // m_eff and r_eff: the pair's effective mass and radius (R* = r_i r_j / (r_i + r_j); for a
  // wall the grain's mass and radius).
  static constexpr int grain_pair = -1;
  virtual double contact_time(int who, int a, int b, double m_eff, double r_eff) const = 0;
  // A wall contact's constants (who: wall id, a: the grain's material).
  virtual void pair_constants(int who, int a, double m_eff, double r_eff, double* out) const = 0;
  // The grain-grain constants of the slots of rows [b, e) of a half list (at each rebuild).
  virtual void pair_constants_rows(const std::uint32_t* row, const std::uint32_t* partner, const double* mass,
                                   const double* radius, const std::uint8_t* material, std::size_t b, std::size_t e,
                                   double* out) const = 0;
  virtual double stored_energy(int who, int a, int b, const double* constants, double delta,
                               const double* history) const = 0;
  virtual bool can_slide(int who, int a, int b) const = 0;
  virtual bool rolls() const = 0;  // the law has a rolling couple (its own energy-budget term)
  // The walls: each may have its own law ([walls.bottom] law = ...); their records per
  // (grain, wall id) slot are these strides (the grain law's when every wall shares it).
  virtual bool wall_rolls() const = 0;
  virtual std::size_t wall_history_stride() const = 0;
  virtual std::size_t wall_constant_stride() const = 0;
  virtual const char* wall_law_name(int w) const = 0;
  virtual bool slot_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
  // A tiled step's crossings [b, e) (SlotForceArgs::cross_slot), before slot_forces of the tiles.
  virtual bool cross_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
  virtual void pair_twice(const PairTwiceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
  virtual int wall_forces(const WallForceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
};

// The law of m.law with the parameter tables of m's materials, pairs and walls.
template <int D>
std::unique_ptr<ContactModel<D>> make_contact_model(const MaterialConfig& m, Isa isa);

}  // namespace grainflow
