// A run split into R spatial domains (issue 19): each domain is a SimulationT over the grains it
// owns and their ghosts, stepping in lockstep with the others; the grains migrate at neighbour
// rebuilds. The result is bit for bit the serial run's (docs/scale-out.md):
//
// - every pair that touches an owned grain is in the domain's list and is evaluated from the
//   same operands as in the serial run (a ghost's predicted x, v, w are its owner's, copied
//   after predict), so a pair across a boundary is evaluated on both sides with the same bits,
//   its tangential history included;
// - each domain's grains are kept in ascending id, so every per-grain sum runs over the same
//   partners in the same order as the serial run's;
// - the rebuild check is a max over the owned grains of every domain, so all domains rebuild at
//   the same steps; at a rebuild the grains are cut again by recursive coordinate bisection
//   balanced by count, and each domain takes every grain it now holds, with its whole state,
//   its wall history and its pairs' histories, from the grain's previous owner (which had all
//   of its pairs: the halo is every grain within r + r_max + skin of the domain);
// - ghosts are corrected with an incomplete force each step and overwritten after the next
//   predict: nothing reads them.
//
// This file runs the domains as threads of one process, meeting at a barrier (the transport the
// MPI backend will replace with messages of the same contents). Not yet supported in a
// decomposed run: the energy budget, the convection and strobe observers, all-pairs detection.
#pragma once

#include <atomic>
#include <barrier>
#include <cstdint>
#include <memory>
#include <vector>

#include "engine/sim/simulation.hpp"

namespace grainflow {

template <int D>
class DomainRun {
 public:
  struct Stats {
    long redistributions = 0;  // rebuilds that cut the domains again (the first one included)
    long migrated = 0;         // grains that changed owner at them (not counting the first)
    std::vector<std::size_t> owned, ghosts;  // per domain, after the last cut
  };

  // R domains of cfg's run over `all` (the serial run's grains in id order).
  DomainRun(const Config& cfg, const Particles<D>& all, int ranks);
  ~DomainRun();
  DomainRun(const DomainRun&) = delete;
  DomainRun& operator=(const DomainRun&) = delete;

  void run(long steps);  // every domain `steps` steps, fused but for the last
  // The owned grains of every domain in id order, and their state hash (the serial run's).
  Particles<D> gather() const;
  std::uint64_t state_hash() const { return particle_state_hash(gather()); }
  const Stats& stats() const { return stats_; }
  int ranks() const { return static_cast<int>(dom_.size()); }
  const SimulationT<D>& domain(int r) const;

 private:
  struct Domain;
  void sync();  // the barrier; throws when another domain failed
  void cut();   // rank 0: the new owners and each domain's new grains
  template <class F>
  void on_all(F f);  // f(domain) on one thread per domain, rethrowing the first failure

  std::vector<std::unique_ptr<Domain>> dom_;
  std::barrier<> bar_;
  std::atomic<bool> failed_{false};
  std::size_t n_ = 0;
  double halo_ = 0.0;               // r_max + skin: a ghost is within r_i + halo_ of the domain
  std::vector<int> owner_;          // per grain id: its domain (-1 before the first cut)
  std::vector<int> new_owner_;      // the cut being made
  std::vector<std::vector<std::uint32_t>> new_ids_;  // per domain: its grains after the cut
  std::vector<double> boxes_;       // per domain: its owned grains' displacement box
  std::vector<std::uint8_t> bad_;   // per domain: a non-finite displacement
  Stats stats_;
};

}  // namespace grainflow
