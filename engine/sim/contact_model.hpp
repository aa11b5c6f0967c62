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
  // wall: the grain-wall parameters instead of the grain-grain ones.
  // m_eff and r_eff: the pair's effective mass and radius (R* = r_i r_j / (r_i + r_j); for a
  // wall the grain's mass and radius).
  // who: grain_pair, or a wall id (each wall has its own parameters).
  static constexpr int grain_pair = -1;
  virtual double contact_time(int who, double m_eff, double r_eff) const = 0;
  virtual void pair_constants(int who, double m_eff, double r_eff, double* out) const = 0;
  // The grain-grain constants of the slots of rows [b, e) of a half list (at each rebuild).
  virtual void pair_constants_rows(const std::uint32_t* row, const std::uint32_t* partner, const double* mass,
                                   const double* radius, std::size_t b, std::size_t e, double* out) const = 0;
  virtual double stored_energy(int who, const double* constants, double delta, const double* history) const = 0;
  virtual bool can_slide(int who) const = 0;
  virtual bool rolls() const = 0;  // the law has a rolling couple (its own energy-budget term)
  virtual bool slot_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
  virtual void pair_twice(const PairTwiceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
  virtual int wall_forces(const WallForceArgs<D>& a, std::size_t b, std::size_t e) const = 0;
};

template <int D>
std::unique_ptr<ContactModel<D>> make_contact_model(LawKind law, const ContactParams& grain,
                                                    const std::array<ContactParams, 6>& walls, bool avx2);

// The wall parameters of a configuration, by wall id.
std::array<ContactParams, 6> wall_params_of(const MaterialConfig& m);

}  // namespace grainflow
