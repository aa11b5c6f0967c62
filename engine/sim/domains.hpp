// A run split into R spatial domains (issue 19): each domain is a SimulationT over the grains it
// owns and their ghosts, stepping in lockstep with the others; the grains migrate at neighbour
// rebuilds. The result is bit for bit the serial run's (docs/scale-out.md):
//
// - every pair that touches an owned grain is in the domain's list and is evaluated from the
//   same operands as in the serial run (a ghost's predicted x, v, w are its owner's, sent after
//   predict), so a pair across a boundary is evaluated on both sides with the same bits, its
//   tangential history included;
// - each domain's grains are kept in ascending id, so every per-grain sum runs over the same
//   partners in the same order as the serial run's;
// - the rebuild check is a max over the owned grains of every domain, so all domains rebuild at
//   the same steps; at a rebuild the grains are cut again by recursive coordinate bisection
//   balanced by count, and each domain receives every grain it now holds, with its whole state,
//   its wall history and its pairs' histories, from the grain's previous owner (which had all
//   of its pairs: the halo is every grain within r + r_small + skin of the domain, with r_small
//   the largest radius of the small grains);
// - the few large grains (the intruder: radius above twice the median) are held by every
//   domain, and a small grain is also a ghost of the domain that owns a large grain it is within
//   r + r_large + skin of, so that one intruder does not widen every domain's halo to its radius;
// - ghosts are corrected with an incomplete force each step and overwritten after the next
//   predict: nothing reads them.
//
// A domain talks to the others only through a Transport (all-to-all messages of doubles and a
// max-reduction): DomainRun runs R domains as threads of one process over an in-memory
// transport; the MPI backend (engine/app) runs one domain per rank over MPI, its outputs read
// from every grain gathered on rank 0 (gather_into). Not supported in a domain's simulation:
// the energy budget (its sums run over every grain in id order, each step), the convection and
// strobe observers (rank 0's gathered view runs them), all-pairs detection.
#pragma once

#include <atomic>
#include <barrier>
#include <cstdint>
#include <memory>
#include <vector>

#include "engine/sim/simulation.hpp"

namespace grainflow {

// One domain's end of the messages between domains. Every domain calls each operation in the
// same order (they are collective).
class Transport {
 public:
  virtual ~Transport() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // send[q]: the doubles for domain q; recv[q] gets what domain q sent to this one (the vectors
  // are reused: a run's messages cost no allocation once they reached their size).
  virtual void alltoallv(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) = 0;
  // The same when every recv[q] already has the size of what q sends (the ghost exchange, whose
  // sizes are fixed between rebuilds): messages only between the domains that exchange ghosts.
  virtual void exchange_sized(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) {
    alltoallv(send, recv);
  }
  virtual void allreduce_max(double* values, int n) = 0;
};

struct DomainStats {
  long rebuilds = 0;                  // neighbour rebuilds (grains migrate and ghosts are renewed at each)
  long cuts = 0;                      // of them, the ones that cut the domains again (the first included)
  long rebalances = 0;                // cuts made because the owned counts drifted apart
  double imbalance = 1.0;             // largest owned count over the mean, after the last rebuild
  long migrated = 0;                  // grains that changed owner (the first cut not counted)
  long migrated_far = 0;              // of those (between cuts), into a domain that shares no face
                                      // with the old one: across two cuts (a corner) in one interval
  long kept = 0;                      // rebuilds at which no grain changed domain or halo
  std::size_t owned = 0, ghosts = 0;  // this domain's, after the last rebuild
  std::size_t ghost_doubles = 0;      // doubles received per step for the ghosts
};

// One domain: a simulation built with every grain (so that dt, t_c and the walls are the serial
// run's), which start() cuts down to its own grains and ghosts.
template <int D>
class Domain final : DomainHooks<D> {
 public:
  Domain(const Config& cfg, const Particles<D>& all, Transport& t);
  // From a simulation of every grain (a checkpoint read on every rank).
  Domain(std::unique_ptr<SimulationT<D>> sim, Transport& t);
  ~Domain() override;
  void start();                // the first cut (collective)
  void run(long steps);        // `steps` steps, fused but for the last (collective)
  Particles<D> gather();       // collective: every domain's owned grains in id order on rank 0
  std::uint64_t state_hash();  // collective: the serial run's hash, on rank 0 (0 elsewhere)
  // Collective: on rank 0 the serial run's simulation at this step, put into `view` (a
  // simulation of every grain, built once: its observers' accumulators stay): the grains, the
  // pair list with its histories, wall histories, reference positions and counters (what a
  // checkpoint that any number of ranks, or a serial run, resumes holds), and this step's contact
  // results that the observers, the trace and the frames read: each pair's contact and sliding
  // flags, normal and squared tangential force (and force, when kept), each grain's wall contact
  // bits and wall forces. `view` is ignored elsewhere. A fused step's predicted state is refused.
  void gather_into(SimulationT<D>* view);
  // Collective: on rank 0 only every grain's position and velocity and the counters into `view`
  // (what the convection sampler reads), the rest of it left as it was.
  void gather_motion_into(SimulationT<D>* view);
  const DomainStats& stats() const { return stats_; }
  // This step's grain-grain contacts whose lower id this domain owns, and its owned grains' wall
  // contacts (summed over the domains: the serial counts).
  std::pair<std::size_t, std::size_t> owned_contacts() const;
  SimulationT<D>& sim() { return *sim_; }

 private:
  void exchange(SimulationT<D>& s, double* box, bool& bad) override;
  void redistribute(SimulationT<D>& s) override;
  const std::uint8_t* owned() const override { return owned_.data(); }
  void sum_exact(std::int64_t* words, int count) override;
  void share_velocities(double* v, double* w) override;

  Transport& t_;
  std::unique_ptr<SimulationT<D>> sim_;
  std::size_t n_ = 0;
  double halo_ = 0.0;  // r_small + skin: every grain's halo about a region
  double skin_ = 0.0;
  // The large grains (ascending id): held by every domain. At each redistribution: where they
  // are and who owns them from now on (the same on every domain).
  std::vector<std::uint32_t> large_;
  std::vector<std::uint8_t> is_large_;  // per grain id
  struct Large {
    Vec<D> x;
    double r;
    int owner;
  };
  std::vector<Large> large_at_;
  // Whether grain (x, r) is needed on domain q other than its owner: a large grain always; a
  // small one when near q's region or near a large grain q owns.
  bool needed_on(const Vec<D>& x, double r, bool large, std::size_t q) const;
  void locate_large(const std::vector<int>& owner_of, const std::vector<double>* cut_owners);
  double rebalance_ = 0.1;  // parallel.rebalance
  bool started_ = false, recut_ = false;
  std::vector<std::array<double, 2 * D>> regions_;  // per domain: lo_0, hi_0, lo_1, hi_1, ...
  std::vector<std::uint32_t> id_;                   // local index -> grain id (ascending)
  std::vector<std::int32_t> local_;                 // grain id -> local index (-1: not here)
  std::vector<std::uint8_t> owned_;                 // per local index
  // Ghost exchange: per domain q, my owned grains that q holds as ghosts, and my ghosts that q
  // owns (local indices, ascending id on both sides).
  std::vector<std::vector<std::uint32_t>> send_, recv_;
  // Reused across steps and rebuilds (fresh vectors at every rebuild were a fifth of the time,
  // in page faults).
  std::vector<std::vector<double>> out_, in_;
  Particles<D> np_;
  std::vector<double> nwh_;
  std::vector<std::uint8_t> nwa_;
  PairListT<D> nl_;
  std::vector<std::int32_t> now_;
  std::vector<std::uint64_t> held_;  // per local grain: the domains holding it as a ghost (bits)
  struct Source {                    // where a grain of the next set comes from
    std::uint32_t id;
    int owner;
    const double* record;  // a record from another domain, or
    std::uint32_t here;    // the local index of a grain that stays (record == nullptr)
  };
  std::vector<Source> rec_;
  DomainStats stats_;
};

// R domains as threads of one process over an in-memory transport (tests, and a model of the
// MPI run that needs no mpirun).
template <int D>
class DomainRun {
 public:
  DomainRun(const Config& cfg, const Particles<D>& all, int ranks);
  ~DomainRun();
  DomainRun(const DomainRun&) = delete;
  DomainRun& operator=(const DomainRun&) = delete;
  void run(long steps);
  std::uint64_t state_hash();
  int ranks() const { return static_cast<int>(dom_.size()); }
  const DomainStats& stats(int r) const { return dom_[static_cast<std::size_t>(r)]->stats(); }
  // Domain r's energy budget (every domain holds the same totals: DomainHooks::sum_exact).
  const EnergyBudget& energy(int r) const { return dom_[static_cast<std::size_t>(r)]->sim().dynamic_state().energy; }

 private:
  class Memory;  // the in-memory transport
  template <class F>
  void on_all(F f);
  std::shared_ptr<Memory> mem_;
  std::vector<std::unique_ptr<Transport>> ends_;
  std::vector<std::unique_ptr<Domain<D>>> dom_;
  std::uint64_t hash_ = 0;
};

}  // namespace grainflow
