// The domains of a decomposed run as threads of one process (see domains.hpp).
#include "engine/sim/domains.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <numeric>
#include <thread>

#include "engine/core/errors.hpp"

namespace grainflow {
namespace {

struct Aborted {};  // another domain failed: unwind without a message of one's own

template <int D>
void append_particle(Particles<D>& to, const Particles<D>& from, std::size_t i) {
  to.x.push_back(from.x[i]);
  to.v.push_back(from.v[i]);
  to.d2.push_back(from.d2[i]);
  to.d3.push_back(from.d3[i]);
  to.d4.push_back(from.d4[i]);
  to.d5.push_back(from.d5[i]);
  to.q.push_back(from.q[i]);
  to.w.push_back(from.w[i]);
  to.q2.push_back(from.q2[i]);
  to.q3.push_back(from.q3[i]);
  to.q4.push_back(from.q4[i]);
  to.q5.push_back(from.q5[i]);
  to.f.push_back(from.f[i]);
  to.tau.push_back(from.tau[i]);
  if constexpr (D == 3) to.orientation.push_back(from.orientation[i]);
  to.radius.push_back(from.radius[i]);
  to.mass.push_back(from.mass[i]);
  to.inv_mass.push_back(from.inv_mass[i]);
  to.inertia.push_back(from.inertia[i]);
  to.inv_inertia.push_back(from.inv_inertia[i]);
  to.type.push_back(from.type[i]);
  to.material.push_back(from.material[i]);
}

// Recursive coordinate bisection balanced by count: at each level the longer extent of the
// grains' bounding box, cut at the count quantile ranks_left / ranks (the grain below the cut
// and the one above it lie on either side; ties broken by id, so the cut is deterministic).
// Fills owner[id] and each domain's region [lo, hi] (infinite at the outside).
template <int D>
void bisect(const std::vector<Vec<D>>& x, std::vector<std::uint32_t> ids, std::array<double, D> lo,
            std::array<double, D> hi, int first, int count, std::vector<int>& owner,
            std::vector<std::pair<std::array<double, D>, std::array<double, D>>>& region) {
  if (count == 1 || ids.empty()) {
    for (std::uint32_t g : ids) owner[g] = first;
    for (int r = first; r < first + count; ++r) region[static_cast<std::size_t>(r)] = {lo, hi};
    if (count > 1)  // no grains left for these ranks: empty regions
      for (int r = first + 1; r < first + count; ++r) region[static_cast<std::size_t>(r)].second = lo;
    return;
  }
  std::array<double, D> mn, mx;
  mn.fill(std::numeric_limits<double>::infinity());
  mx.fill(-std::numeric_limits<double>::infinity());
  for (std::uint32_t g : ids)
    for (int c = 0; c < D; ++c) {
      mn[static_cast<std::size_t>(c)] = std::min(mn[static_cast<std::size_t>(c)], x[g][c]);
      mx[static_cast<std::size_t>(c)] = std::max(mx[static_cast<std::size_t>(c)], x[g][c]);
    }
  int axis = 0;
  for (int c = 1; c < D; ++c)
    if (mx[static_cast<std::size_t>(c)] - mn[static_cast<std::size_t>(c)] >
        mx[static_cast<std::size_t>(axis)] - mn[static_cast<std::size_t>(axis)])
      axis = c;
  std::sort(ids.begin(), ids.end(), [&](std::uint32_t a, std::uint32_t b) {
    return x[a][axis] < x[b][axis] || (x[a][axis] == x[b][axis] && a < b);
  });
  const int left = count / 2;
  const std::size_t k = ids.size() * static_cast<std::size_t>(left) / static_cast<std::size_t>(count);
  double cut = 0.0;
  if (k == 0)
    cut = x[ids.front()][axis];
  else
    cut = 0.5 * (x[ids[k - 1]][axis] + x[ids[k]][axis]);
  std::array<double, D> hi_left = hi, lo_right = lo;
  hi_left[static_cast<std::size_t>(axis)] = cut;
  lo_right[static_cast<std::size_t>(axis)] = cut;
  std::vector<std::uint32_t> right(ids.begin() + static_cast<long>(k), ids.end());
  ids.resize(k);
  bisect<D>(x, std::move(ids), lo, hi_left, first, left, owner, region);
  bisect<D>(x, std::move(right), lo_right, hi, first + left, count - left, owner, region);
}

}  // namespace

template <int D>
struct DomainRun<D>::Domain final : DomainHooks<D> {
  DomainRun& run;
  int rank;
  std::unique_ptr<SimulationT<D>> sim;
  std::vector<std::uint32_t> id;     // local index -> grain id (ascending)
  std::vector<std::int32_t> local;   // grain id -> local index (-1: not here)
  std::vector<std::uint8_t> owned;   // per local index
  std::vector<std::uint32_t> ghosts;  // local indices of the ghosts

  Domain(DomainRun& r, int k, const Config& cfg, const Particles<D>& all)
      : run(r), rank(k), sim(std::make_unique<SimulationT<D>>(cfg, all)) {
    id.resize(all.size());
    std::iota(id.begin(), id.end(), 0u);
    local.resize(all.size());
    std::iota(local.begin(), local.end(), 0);
    owned.assign(all.size(), 1);
    sim->set_domain_hooks(this);
  }

  void exchange(SimulationT<D>& s, double* box, bool& bad) override {
    // The box of the owned grains' displacements since the last rebuild, as predict forms it.
    constexpr std::size_t nb = displacement_box_size<D>;
    double* mine = run.boxes_.data() + nb * static_cast<std::size_t>(rank);
    std::fill(mine, mine + nb, -std::numeric_limits<double>::infinity());
    bool my_bad = false;
    const auto& p = s.particles();
    const auto& ref = s.reference_positions();
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (!owned[i]) continue;
      double d2 = 0.0;
      for (int c = 0; c < D; ++c) {
        const double d = p.x[i][c] - ref[i][c];
        mine[2 * c] = std::max(mine[2 * c], -d);
        mine[2 * c + 1] = std::max(mine[2 * c + 1], d);
        d2 += d * d;
        my_bad = my_bad || !std::isfinite(d);
      }
      mine[2 * D] = std::max(mine[2 * D], d2);
    }
    run.bad_[static_cast<std::size_t>(rank)] = my_bad;
    run.sync();
    // Every owner has predicted: copy the ghosts' x, v, w (owners are only read, ghosts only
    // written, so the domains do this at once), and reduce the boxes.
    auto& pm = s.particles_mut();
    for (std::uint32_t gi : ghosts) {
      const std::uint32_t g = id[gi];
      const Domain& o = *run.dom_[static_cast<std::size_t>(run.owner_[g])];
      const auto& op = o.sim->particles();
      const auto oi = static_cast<std::size_t>(o.local[g]);
      pm.x[gi] = op.x[oi];
      pm.v[gi] = op.v[oi];
      pm.w[gi] = op.w[oi];
    }
    std::fill(box, box + nb, -std::numeric_limits<double>::infinity());
    bad = false;
    for (std::size_t r = 0; r < run.dom_.size(); ++r) {
      for (std::size_t c = 0; c < nb; ++c) box[c] = std::max(box[c], run.boxes_[nb * r + c]);
      bad = bad || run.bad_[r];
    }
    run.sync();
  }

  void redistribute(SimulationT<D>& s) override {
    run.sync();
    if (rank == 0) run.cut();
    run.sync();
    // This domain's grains from their previous owners (before the first cut: itself).
    const std::vector<std::uint32_t>& ids = run.new_ids_[static_cast<std::size_t>(rank)];
    std::vector<std::int32_t> now(run.n_, -1);
    for (std::size_t a = 0; a < ids.size(); ++a) now[ids[a]] = static_cast<std::int32_t>(a);
    Particles<D> p;
    std::vector<double> wh;
    std::vector<std::uint8_t> wa;
    PairListT<D> l;
    const std::size_t hs = s.pairs().history_stride;
    const std::size_t wall_hs = s.law().wall_history_stride();
    l.history_stride = hs;
    l.row.assign(ids.size() + 1, 0);
    for (std::size_t a = 0; a < ids.size(); ++a) {
      const std::uint32_t g = ids[a];
      const Domain& o =
          run.owner_[g] < 0 ? *this : *run.dom_[static_cast<std::size_t>(run.owner_[g])];
      const auto oi = static_cast<std::size_t>(o.local[g]);
      const SimulationT<D>& os = *o.sim;
      append_particle(p, os.particles(), oi);
      const std::size_t wbase = wall_hs * SimulationT<D>::walls * oi;
      wh.insert(wh.end(), os.wall_history().begin() + static_cast<long>(wbase),
                os.wall_history().begin() + static_cast<long>(wbase + wall_hs * SimulationT<D>::walls));
      wa.push_back(os.wall_contacts()[oi]);
      // The grain's row (its pairs with higher ids) as its owner has it: complete there.
      const PairListT<D>& ol = os.pairs();
      if (oi + 1 < ol.row.size())
        for (std::uint32_t k = ol.row[oi]; k < ol.row[oi + 1]; ++k) {
          const std::int32_t b = now[o.id[ol.partner[k]]];
          if (b < 0) continue;  // not held here: the pair does not concern this domain
          l.partner.push_back(static_cast<std::uint32_t>(b));
          l.history_old.insert(l.history_old.end(), ol.history_old.begin() + static_cast<long>(hs * k),
                               ol.history_old.begin() + static_cast<long>(hs * (k + 1)));
        }
      l.row[a + 1] = static_cast<std::uint32_t>(l.partner.size());
    }
    run.sync();  // every domain has read the old state: now each replaces its own
    s.replace_particles(std::move(p), std::move(wh), std::move(wa), std::move(l));
    id = ids;
    local = std::move(now);
    owned.assign(ids.size(), 0);
    ghosts.clear();
    for (std::size_t a = 0; a < ids.size(); ++a) {
      if (run.new_owner_[ids[a]] == rank)
        owned[a] = 1;
      else
        ghosts.push_back(static_cast<std::uint32_t>(a));
    }
    run.sync();
    if (rank == 0) {
      long moved = 0;
      for (std::size_t g = 0; g < run.n_; ++g) moved += run.owner_[g] >= 0 && run.owner_[g] != run.new_owner_[g];
      run.stats_.migrated += moved;
      ++run.stats_.redistributions;
      run.owner_ = run.new_owner_;
      for (std::size_t r = 0; r < run.dom_.size(); ++r) {
        const Domain& d = *run.dom_[r];
        run.stats_.owned[r] = d.id.size() - d.ghosts.size();
        run.stats_.ghosts[r] = d.ghosts.size();
      }
    }
    run.sync();
  }
};

template <int D>
DomainRun<D>::DomainRun(const Config& cfg, const Particles<D>& all, int ranks)
    : bar_(ranks < 1 ? 1 : ranks), n_(all.size()) {
  if (ranks < 1) throw InputError(cfg.source + ": a decomposed run needs at least 1 domain, got " + std::to_string(ranks));
  if (cfg.simulation.energy_budget)
    throw InputError(cfg.source + ": key 'simulation.energy_budget' = true: not yet supported in a decomposed run");
  if (cfg.observe.convection_nx > 0 || cfg.observe.strobe_phase >= 0)
    throw InputError(cfg.source + ": the convection and strobe observers are not yet supported in a decomposed run");
  if (all.size() < static_cast<std::size_t>(ranks))
    throw InputError(cfg.source + ": " + std::to_string(ranks) + " domains for " + std::to_string(all.size()) +
                     " grains: every domain needs at least one grain");
  if (cfg.simulation.detector == DetectorKind::all_pairs)
    throw InputError(cfg.source + ": key 'simulation.detector' = \"all-pairs\": a decomposed run needs a skin "
                     "(verlet-list or cells)");
  double r_max = 0.0;
  for (double r : all.radius) r_max = std::max(r_max, r);
  owner_.assign(n_, -1);
  new_owner_.assign(n_, -1);
  new_ids_.resize(static_cast<std::size_t>(ranks));
  boxes_.assign(displacement_box_size<D> * static_cast<std::size_t>(ranks), 0.0);
  bad_.assign(static_cast<std::size_t>(ranks), 0);
  stats_.owned.assign(static_cast<std::size_t>(ranks), 0);
  stats_.ghosts.assign(static_cast<std::size_t>(ranks), 0);
  for (int r = 0; r < ranks; ++r) dom_.push_back(std::make_unique<Domain>(*this, r, cfg, all));
  halo_ = r_max + dom_.front()->sim->derived().skin;
  on_all([](Domain& d) { d.sim->domain_start(); });
}

template <int D>
DomainRun<D>::~DomainRun() = default;

template <int D>
void DomainRun<D>::sync() {
  bar_.arrive_and_wait();
  if (failed_.load()) throw Aborted{};
}

template <int D>
template <class F>
void DomainRun<D>::on_all(F f) {
  std::exception_ptr first;
  std::mutex m;
  std::vector<std::thread> threads;
  for (auto& d : dom_)
    threads.emplace_back([&, dp = d.get()] {
      try {
        f(*dp);
      } catch (const Aborted&) {
        bar_.arrive_and_drop();
      } catch (...) {
        {
          std::lock_guard<std::mutex> lock(m);
          if (!first) first = std::current_exception();
        }
        failed_ = true;
        bar_.arrive_and_drop();
      }
    });
  for (auto& t : threads) t.join();
  if (first) std::rethrow_exception(first);
}

template <int D>
void DomainRun<D>::run(long steps) {
  on_all([steps](Domain& d) {
    for (long s = 0; s < steps; ++s) d.sim->step(s + 1 < steps);
  });
}

// Rank 0, between barriers: every domain's owned grains at their predicted positions, cut
// again; each domain's new grains are its owned ones and every grain within r_i + halo_ of its
// region (so every candidate pair of an owned grain is held: |x_i - x_j| < r_i + r_j + skin).
template <int D>
void DomainRun<D>::cut() {
  std::vector<Vec<D>> x(n_);
  std::vector<double> radius(n_);
  for (std::size_t g = 0; g < n_; ++g) {
    const Domain& o = *dom_[static_cast<std::size_t>(owner_[g] < 0 ? 0 : owner_[g])];
    const auto i = static_cast<std::size_t>(o.local[g]);
    x[g] = o.sim->particles().x[i];
    radius[g] = o.sim->particles().radius[i];
  }
  const int ranks = static_cast<int>(dom_.size());
  std::vector<std::pair<std::array<double, D>, std::array<double, D>>> region(static_cast<std::size_t>(ranks));
  std::array<double, D> lo, hi;
  lo.fill(-std::numeric_limits<double>::infinity());
  hi.fill(std::numeric_limits<double>::infinity());
  std::vector<std::uint32_t> ids(n_);
  std::iota(ids.begin(), ids.end(), 0u);
  bisect<D>(x, std::move(ids), lo, hi, 0, ranks, new_owner_, region);
  for (int r = 0; r < ranks; ++r) {
    const auto& [rl, rh] = region[static_cast<std::size_t>(r)];
    auto& mine = new_ids_[static_cast<std::size_t>(r)];
    mine.clear();
    for (std::size_t g = 0; g < n_; ++g) {
      if (new_owner_[g] == r) {
        mine.push_back(static_cast<std::uint32_t>(g));
        continue;
      }
      double d2 = 0.0;
      for (int c = 0; c < D; ++c) {
        const double below = rl[static_cast<std::size_t>(c)] - x[g][c], above = x[g][c] - rh[static_cast<std::size_t>(c)];
        const double out = std::max({below, above, 0.0});
        d2 += out * out;
      }
      const double reach = radius[g] + halo_;
      if (d2 < reach * reach) mine.push_back(static_cast<std::uint32_t>(g));
    }
  }
}

template <int D>
Particles<D> DomainRun<D>::gather() const {
  Particles<D> p;
  for (std::size_t g = 0; g < n_; ++g) {
    const Domain& o = *dom_[static_cast<std::size_t>(owner_[g])];
    append_particle(p, o.sim->particles(), static_cast<std::size_t>(o.local[g]));
  }
  return p;
}

template <int D>
const SimulationT<D>& DomainRun<D>::domain(int r) const {
  return *dom_[static_cast<std::size_t>(r)]->sim;
}

template class DomainRun<2>;
template class DomainRun<3>;

}  // namespace grainflow
