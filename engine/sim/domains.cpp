// The domains of a decomposed run (see domains.hpp): the cut, the ghost exchange, the migration
// records, and R domains as threads over an in-memory transport.
#include "engine/sim/domains.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "engine/core/errors.hpp"

namespace grainflow {
namespace {

// --- packing into doubles (ids, counts and bytes are exact in a double) ---

inline void put(std::vector<double>& b, double v) { b.push_back(v); }
template <int K>
void put(std::vector<double>& b, const Vec<K>& v) {
  for (int c = 0; c < K; ++c) b.push_back(v[c]);
}
inline void get(const double*& p, double& v) { v = *p++; }
template <int K>
void get(const double*& p, Vec<K>& v) {
  for (int c = 0; c < K; ++c) v[c] = *p++;
}

// Every field of grain i, in a fixed order.
template <int D>
void put_particle(std::vector<double>& b, const Particles<D>& p, std::size_t i) {
  // (A Verlet run holds no d3..d5, q3..q5: sent as zeros, the layout is fixed.)
  const Vec<D> zv = Vec<D>::Zero();
  const Spin<D> zs = SpinTraits<D>::zero();
  for (const auto* a : {&p.x, &p.v, &p.d2, &p.d3, &p.d4, &p.d5, &p.f}) put(b, a->empty() ? zv : (*a)[i]);
  for (const auto* a : {&p.q, &p.w, &p.q2, &p.q3, &p.q4, &p.q5, &p.tau}) put(b, a->empty() ? zs : (*a)[i]);
  if constexpr (D == 3)
    for (double c : p.orientation[i]) b.push_back(c);
  for (const auto* a : {&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia}) b.push_back((*a)[i]);
  b.push_back(static_cast<double>(p.type[i]));
  b.push_back(static_cast<double>(p.material[i]));
}

template <int D>
void append_particle(Particles<D>& to, const Particles<D>& from, std::size_t i) {
  for (auto [t, f] : {std::pair{&to.x, &from.x},
                      {&to.v, &from.v},
                      {&to.d2, &from.d2},
                      {&to.d3, &from.d3},
                      {&to.d4, &from.d4},
                      {&to.d5, &from.d5},
                      {&to.f, &from.f}})
    if (!f->empty()) t->push_back((*f)[i]);
  for (auto [t, f] : {std::pair{&to.q, &from.q},
                      {&to.w, &from.w},
                      {&to.q2, &from.q2},
                      {&to.q3, &from.q3},
                      {&to.q4, &from.q4},
                      {&to.q5, &from.q5},
                      {&to.tau, &from.tau}})
    if (!f->empty()) t->push_back((*f)[i]);
  if constexpr (D == 3) to.orientation.push_back(from.orientation[i]);
  for (auto [t, f] : {std::pair{&to.radius, &from.radius},
                      {&to.mass, &from.mass},
                      {&to.inv_mass, &from.inv_mass},
                      {&to.inertia, &from.inertia},
                      {&to.inv_inertia, &from.inv_inertia}})
    t->push_back((*f)[i]);
  to.type.push_back(from.type[i]);
  to.material.push_back(from.material[i]);
}

template <int D>
void clear_particles(Particles<D>& p) {
  for (auto* a : {&p.x, &p.v, &p.d2, &p.d3, &p.d4, &p.d5, &p.f}) a->clear();
  for (auto* a : {&p.q, &p.w, &p.q2, &p.q3, &p.q4, &p.q5, &p.tau}) a->clear();
  p.orientation.clear();
  for (auto* a : {&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia}) a->clear();
  p.type.clear();
  p.material.clear();
}

// The doubles put_particle writes per grain.
template <int D>
constexpr std::size_t particle_doubles = 7 * D + 7 * rot_dofs<D> + (D == 3 ? 4 : 0) + 7;

template <int D>
void get_particle(const double*& s, Particles<D>& p) {
  p.x.emplace_back();
  get(s, p.x.back());
  for (auto* a : {&p.v, &p.d2, &p.d3, &p.d4, &p.d5, &p.f}) {
    a->emplace_back();
    get(s, a->back());
  }
  for (auto* a : {&p.q, &p.w, &p.q2, &p.q3, &p.q4, &p.q5, &p.tau}) {
    a->emplace_back();
    get(s, a->back());
  }
  if constexpr (D == 3) {
    std::array<double, 4> o;
    for (double& c : o) c = *s++;
    p.orientation.push_back(o);
  }
  for (auto* a : {&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia}) a->push_back(*s++);
  p.type.push_back(static_cast<ParticleType>(static_cast<int>(*s++)));
  p.material.push_back(static_cast<std::uint8_t>(*s++));
}

// Recursive coordinate bisection balanced by count: at each level the longer extent of the
// grains' bounding box, cut at the count quantile left / count (ties broken by id, so the cut is
// deterministic). Fills owner[id] and each domain's region [lo, hi] (infinite at the outside).
template <int D>
void bisect(const std::vector<Vec<D>>& x, std::vector<std::uint32_t> ids, std::array<double, D> lo,
            std::array<double, D> hi, int first, int count, std::vector<int>& owner,
            std::vector<std::pair<std::array<double, D>, std::array<double, D>>>& region) {
  if (count == 1) {
    for (std::uint32_t g : ids) owner[g] = first;
    region[static_cast<std::size_t>(first)] = {lo, hi};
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
  const double cut = k == 0 ? x[ids.front()][axis] : 0.5 * (x[ids[k - 1]][axis] + x[ids[k]][axis]);
  std::array<double, D> hi_left = hi, lo_right = lo;
  hi_left[static_cast<std::size_t>(axis)] = cut;
  lo_right[static_cast<std::size_t>(axis)] = cut;
  std::vector<std::uint32_t> right(ids.begin() + static_cast<long>(k), ids.end());
  ids.resize(k);
  bisect<D>(x, std::move(ids), lo, hi_left, first, left, owner, region);
  bisect<D>(x, std::move(right), lo_right, hi, first + left, count - left, owner, region);
}

// Whether a grain at x with radius r is within r + halo of a region: its holders are its owner
// and every domain it is near (the same test at the cut, at each migration and for the ghost
// lists, so sender and receiver agree).
// Whether two regions (boxes) share a face: they touch along one axis and overlap with a positive
// length along every other (a grain crossing from one to the other crossed one cut).
template <int D>
bool share_face(const std::array<double, 2 * D>& a, const std::array<double, 2 * D>& b) {
  int touching = 0;
  for (std::size_t c = 0; c < static_cast<std::size_t>(D); ++c) {
    const double lo = std::max(a[2 * c], b[2 * c]), hi = std::min(a[2 * c + 1], b[2 * c + 1]);
    if (hi < lo) return false;  // apart along c
    if (hi == lo) ++touching;   // they meet at a plane normal to c
  }
  return touching == 1;
}

// The most words Domain::sum_exact adds (the energy budget sends 11).
constexpr std::size_t max_exact_words = 16;

// At most this many large grains are held by every domain (more, and they are small grains).
constexpr std::size_t max_large = 64;

template <int D>
bool near(const Vec<D>& x, double r, const std::array<double, 2 * D>& region, double halo) {
  double d2 = 0.0;
  for (int c = 0; c < D; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    const double o = std::max({region[2 * uc] - x[c], x[c] - region[2 * uc + 1], 0.0});
    d2 += o * o;
  }
  const double reach = r + halo;
  return d2 < reach * reach;
}

template <int D>
bool inside(const Vec<D>& x, const std::array<double, 2 * D>& region) {
  for (int c = 0; c < D; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    if (!(x[c] >= region[2 * uc] && x[c] < region[2 * uc + 1])) return false;
  }
  return true;
}

// The cut (on rank 0), packed for the broadcast as [owner of every id] + [each domain's region
// as lo_0, hi_0, lo_1, hi_1, ...].
template <int D>
std::vector<double> cut(const std::vector<Vec<D>>& x, int ranks) {
  const std::size_t n = x.size();
  std::vector<int> owner(n, 0);
  std::vector<std::pair<std::array<double, D>, std::array<double, D>>> region(static_cast<std::size_t>(ranks));
  std::array<double, D> lo, hi;
  lo.fill(-std::numeric_limits<double>::infinity());
  hi.fill(std::numeric_limits<double>::infinity());
  std::vector<std::uint32_t> ids(n);
  std::iota(ids.begin(), ids.end(), 0u);
  bisect<D>(x, std::move(ids), lo, hi, 0, ranks, owner, region);
  std::vector<double> out(owner.begin(), owner.end());
  for (const auto& [rl, rh] : region)
    for (int c = 0; c < D; ++c) {
      out.push_back(rl[static_cast<std::size_t>(c)]);
      out.push_back(rh[static_cast<std::size_t>(c)]);
    }
  return out;
}

}  // namespace

template <int D>
Domain<D>::Domain(const Config& cfg, const Particles<D>& all, Transport& t)
    : Domain(std::make_unique<SimulationT<D>>(cfg, all), t) {}

template <int D>
Domain<D>::Domain(std::unique_ptr<SimulationT<D>> sim, Transport& t)
    : t_(t), sim_(std::move(sim)), n_(sim_->particles().size()) {
  const Config& cfg = sim_->config();
  const Particles<D>& all = sim_->particles();
  const int ranks = t.size();
  if (cfg.observe.convection_nx > 0 || cfg.observe.strobe_phase >= 0)
    throw InputError(cfg.source +
                     ": the convection and strobe observers ([observe] convection_nx, strobe_phase) are "
                     "not yet supported in a decomposed run");
  if (cfg.simulation.detector == DetectorKind::all_pairs)
    throw InputError(cfg.source +
                     ": key 'simulation.detector' = \"all-pairs\": a decomposed run needs a skin "
                     "(verlet-list or cells)");
  if (all.size() < static_cast<std::size_t>(ranks))
    throw InputError(cfg.source + ": " + std::to_string(ranks) + " domains for " + std::to_string(all.size()) +
                     " grains: every domain needs at least one grain");
  // Large grains: radius above twice the median (as tools/halo_model.py counts them), when there
  // are few (every domain holds them and every step sends them to every domain); the others'
  // halo is then set by the largest small grain.
  skin_ = sim_->derived().skin;
  std::vector<double> radii(all.radius.begin(), all.radius.end());
  std::nth_element(radii.begin(), radii.begin() + static_cast<long>(radii.size() / 2), radii.end());
  const double large_above = 2.0 * radii[radii.size() / 2];
  is_large_.assign(n_, 0);
  for (std::size_t g = 0; g < n_; ++g)
    if (all.radius[g] > large_above) large_.push_back(static_cast<std::uint32_t>(g));
  if (large_.size() > max_large) large_.clear();
  for (std::uint32_t g : large_) is_large_[g] = 1;
  double r_small = 0.0;
  for (std::size_t g = 0; g < n_; ++g)
    if (!is_large_[g]) r_small = std::max(r_small, all.radius[g]);
  halo_ = r_small + skin_;
  rebalance_ = cfg.parallel.rebalance;
  id_.resize(n_);
  std::iota(id_.begin(), id_.end(), 0u);
  local_.resize(n_);
  std::iota(local_.begin(), local_.end(), 0);
  owned_.assign(n_, 1);
  send_.resize(static_cast<std::size_t>(ranks));
  recv_.resize(static_cast<std::size_t>(ranks));
  sim_->set_domain_hooks(this);
}

template <int D>
Domain<D>::~Domain() = default;

template <int D>
void Domain<D>::start() {
  sim_->domain_start();
  started_ = true;
}

template <int D>
void Domain<D>::run(long steps) {
  for (long s = 0; s < steps; ++s) sim_->step(s + 1 < steps);
}

template <int D>
void Domain<D>::exchange(SimulationT<D>& s, double* box, bool& bad) {
  // The box of the owned grains' displacements since the last rebuild, as predict forms it,
  // and a non-finite one; reduced over every domain.
  constexpr std::size_t nb = displacement_box_size<D>;
  double red[nb + 1];
  std::fill(red, red + nb + 1, -std::numeric_limits<double>::infinity());
  const auto& p = s.particles();
  const auto& ref = s.reference_positions();
  bool my_bad = false;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!owned_[i]) continue;
    double d2 = 0.0;
    for (int c = 0; c < D; ++c) {
      const double d = p.x[i][c] - ref[i][c];
      red[2 * c] = std::max(red[2 * c], -d);
      red[2 * c + 1] = std::max(red[2 * c + 1], d);
      d2 += d * d;
      my_bad = my_bad || !std::isfinite(d);
    }
    red[2 * D] = std::max(red[2 * D], d2);
  }
  red[nb] = my_bad ? 1.0 : 0.0;
  t_.allreduce_max(red, static_cast<int>(nb + 1));
  std::copy(red, red + nb, box);
  bad = red[nb] > 0.0;
  // The ghosts' predicted x, v, w from their owners.
  const std::size_t ranks = send_.size();
  out_.resize(ranks);
  for (std::size_t q = 0; q < ranks; ++q) {
    out_[q].clear();
    for (std::uint32_t i : send_[q]) {
      put(out_[q], p.x[i]);
      put(out_[q], p.v[i]);
      put(out_[q], p.w[i]);
    }
  }
  in_.resize(ranks);
  for (std::size_t q = 0; q < ranks; ++q)
    in_[q].resize(recv_[q].size() * static_cast<std::size_t>(2 * D + rot_dofs<D>));
  t_.exchange_sized(out_, in_);
  auto& pm = s.particles_mut();
  for (std::size_t q = 0; q < ranks; ++q) {
    const double* at = in_[q].data();
    for (std::uint32_t i : recv_[q]) {
      get(at, pm.x[i]);
      get(at, pm.v[i]);
      get(at, pm.w[i]);
    }
  }
}

// The energy budget's exact sums (SimulationT::accumulate_budget): count - 1 words are pairs
// (high, low) of __int128 fixed-point sums, the last a count; every domain's, added in domain
// order (exactly: the order does not matter), the same total on every domain. The words travel
// as the bits of doubles.
template <int D>
void Domain<D>::sum_exact(std::int64_t* words, int count) {
  const auto ur = static_cast<std::size_t>(t_.size());
  const auto n = static_cast<std::size_t>(count);
  if (n > max_exact_words) throw std::logic_error("domain: too many exact sums");
  // (out_ and in_, the ghost exchange's buffers, are free between exchanges: no allocation.)
  out_.resize(ur);
  for (auto& o : out_) {
    o.resize(n);
    std::memcpy(o.data(), words, n * sizeof(double));
  }
  t_.alltoallv(out_, in_);
  const std::size_t pairs = (n - 1) / 2;
  unsigned __int128 sum[max_exact_words] = {};
  std::int64_t tally = 0;
  for (const auto& m : in_) {
    std::int64_t w[max_exact_words];
    std::memcpy(w, m.data(), n * sizeof(double));
    for (std::size_t q = 0; q < pairs; ++q)
      sum[q] += (static_cast<unsigned __int128>(static_cast<std::uint64_t>(w[2 * q])) << 64) |
                static_cast<std::uint64_t>(w[2 * q + 1]);
    tally += w[n - 1];
  }
  for (std::size_t q = 0; q < pairs; ++q) {
    words[2 * q] = static_cast<std::int64_t>(static_cast<std::uint64_t>(sum[q] >> 64));
    words[2 * q + 1] = static_cast<std::int64_t>(static_cast<std::uint64_t>(sum[q]));
  }
  words[n - 1] = tally;
}

template <int D>
void Domain<D>::share_velocities(double* v, double* w) {
  constexpr int RD = rot_dofs<D>;
  const std::size_t ranks = send_.size();
  out_.resize(ranks);
  for (std::size_t q = 0; q < ranks; ++q) {
    out_[q].clear();
    for (std::uint32_t i : send_[q]) {
      out_[q].insert(out_[q].end(), v + D * i, v + D * (i + 1));
      out_[q].insert(out_[q].end(), w + RD * i, w + RD * (i + 1));
    }
  }
  in_.resize(ranks);
  for (std::size_t q = 0; q < ranks; ++q) in_[q].resize(recv_[q].size() * static_cast<std::size_t>(D + RD));
  t_.exchange_sized(out_, in_);
  for (std::size_t q = 0; q < ranks; ++q) {
    const double* at = in_[q].data();
    for (std::uint32_t i : recv_[q]) {
      std::copy(at, at + D, v + D * i);
      std::copy(at + D, at + D + RD, w + RD * i);
      at += D + RD;
    }
  }
}

template <int D>
bool Domain<D>::needed_on(const Vec<D>& x, double r, bool large, std::size_t q) const {
  if (large) return true;
  if (near<D>(x, r, regions_[q], halo_)) return true;
  for (const Large& l : large_at_) {
    if (static_cast<std::size_t>(l.owner) != q) continue;
    const double reach = r + l.r + skin_;
    if ((x - l.x).squaredNorm() < reach * reach) return true;
  }
  return false;
}

// Where the large grains are and who owns them after this redistribution, on every domain alike:
// the cut's owners, or (between cuts) the region each is in, as the owner decides for its own.
template <int D>
void Domain<D>::locate_large(const std::vector<int>& owner_of, const std::vector<double>* cut_owners) {
  large_at_.clear();
  const auto& p = sim_->particles();
  for (std::uint32_t g : large_) {
    const std::int32_t a = local_[g];
    if (a < 0) throw std::logic_error("domain: a large grain is not held here");
    const auto ua = static_cast<std::size_t>(a);
    int o = -1;
    if (cut_owners) {
      o = static_cast<int>((*cut_owners)[g]);
    } else if (owned_[ua]) {
      o = owner_of[ua];
    } else {
      for (std::size_t q = 0; q < recv_.size() && o < 0; ++q)  // its owner until now
        if (std::binary_search(recv_[q].begin(), recv_[q].end(), static_cast<std::uint32_t>(a)))
          o = static_cast<int>(q);
      for (std::size_t r = 0; r < regions_.size(); ++r)
        if (inside<D>(p.x[ua], regions_[r])) {
          o = static_cast<int>(r);
          break;
        }
    }
    large_at_.push_back({p.x[ua], p.radius[ua], o});
  }
}

// At a rebuild. Between cuts the regions stay: each owned grain goes to the region it is in now
// (migration), with a copy to every region it is near (ghosts). The first time, and when the
// owned counts have drifted apart by more than parallel.rebalance, rank 0 cuts again from every
// owned grain's position. Either way every grain's record comes from its previous owner.
template <int D>
void Domain<D>::redistribute(SimulationT<D>& s) {
  const int ranks = t_.size(), me = t_.rank();
  const auto ur = static_cast<std::size_t>(ranks);
  const bool full = !started_ || recut_;
  const auto& p = s.particles();
  std::vector<int> owner_of;  // per local index: the grain's owner from now on (own grains only)
  owner_of.assign(p.size(), -1);
  if (full) {
    std::vector<std::vector<double>> out(ur);
    if (started_ || me == 0)
      for (std::size_t i = 0; i < p.size(); ++i)
        if (owned_[i]) {
          out[0].push_back(static_cast<double>(id_[i]));
          put(out[0], p.x[i]);
        }
    std::vector<std::vector<double>> in, msg_in;
    t_.alltoallv(out, in);
    std::vector<std::vector<double>> cast(ur);
    if (me == 0) {
      std::vector<Vec<D>> x(n_);
      for (const auto& m : in)
        for (const double* a = m.data(); a < m.data() + m.size();) {
          const auto g = static_cast<std::size_t>(*a++);
          get(a, x[g]);
        }
      const std::vector<double> c = cut<D>(x, ranks);
      for (auto& m : cast) m = c;
    }
    t_.alltoallv(cast, msg_in);
    const std::vector<double>& msg = msg_in[0];
    regions_.assign(ur, {});
    for (std::size_t r = 0; r < ur; ++r)
      for (std::size_t c = 0; c < 2 * D; ++c) regions_[r][c] = msg[n_ + 2 * D * r + c];
    for (std::size_t i = 0; i < p.size(); ++i) owner_of[i] = static_cast<int>(msg[id_[i]]);
    locate_large(owner_of, &msg);
    recut_ = false;
    ++stats_.cuts;
  } else {
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (!owned_[i]) continue;
      owner_of[i] = me;  // (a grain outside every region, impossible as they tile space, stays)
      for (std::size_t r = 0; r < ur; ++r)
        if (inside<D>(p.x[i], regions_[r])) {
          owner_of[i] = static_cast<int>(r);
          break;
        }
    }
    locate_large(owner_of, nullptr);
    // Most rebuilds move no grain across a region and no grain into or out of a halo: then every
    // domain keeps its grains as they are (a ghost's x, v, w are exact, the rest of its state is
    // never read) and only the list is rebuilt. Checked on every domain, agreed by a reduction.
    if (ur <= 64) {
      std::vector<std::uint64_t>& held = held_;
      held.assign(p.size(), 0);
      for (std::size_t q = 0; q < ur; ++q)
        for (std::uint32_t i : send_[q]) held[i] |= std::uint64_t{1} << q;
      double changed = 0.0;
      for (std::size_t i = 0; i < p.size() && changed == 0.0; ++i) {
        if (!owned_[i]) continue;
        if (owner_of[i] != me) {
          changed = 1.0;
          break;
        }
        std::uint64_t now_held = 0;
        for (std::size_t q = 0; q < ur; ++q)
          if (static_cast<int>(q) != me && needed_on(p.x[i], p.radius[i], is_large_[id_[i]], q))
            now_held |= std::uint64_t{1} << q;
        if (now_held != held[i]) changed = 1.0;
      }
      t_.allreduce_max(&changed, 1);
      if (changed == 0.0) {
        ++stats_.rebuilds;
        ++stats_.kept;
        return;
      }
    }
  }
  // Each grain's record from its previous owner to its new owner and every domain it is near
  // (before the first cut every domain holds every grain and serves itself).
  const std::size_t hs = s.pairs().history_stride;
  const std::size_t whs = s.law().wall_history_stride() * SimulationT<D>::walls;
  const auto& wa = s.wall_contacts();
  const PairListT<D>& ol = s.pairs();
  auto pack = [&](std::vector<double>& b, std::size_t i, int owner) {
    b.push_back(static_cast<double>(id_[i]));
    b.push_back(static_cast<double>(owner));
    put_particle(b, p, i);
    b.insert(b.end(), s.wall_history_of(i), s.wall_history_of(i) + whs);
    b.push_back(static_cast<double>(wa[i]));
    const std::uint32_t k0 = ol.row[i], k1 = ol.row[i + 1];
    b.push_back(static_cast<double>(k1 - k0));
    for (std::uint32_t k = k0; k < k1; ++k) {
      b.push_back(static_cast<double>(id_[ol.partner[k]]));
      b.insert(b.end(), ol.history_old.begin() + static_cast<long>(hs * k),
               ol.history_old.begin() + static_cast<long>(hs * (k + 1)));
    }
  };
  // A grain that stays here (owned or as a ghost) is copied over directly, without a record.
  std::vector<Source>& rec = rec_;
  rec.clear();
  out_.resize(ur);
  for (auto& o : out_) o.clear();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!owned_[i]) continue;
    const int o = owner_of[i];
    for (std::size_t q = 0; q < ur; ++q) {
      if (static_cast<int>(q) != o && !needed_on(p.x[i], p.radius[i], is_large_[id_[i]], q)) continue;
      if (static_cast<int>(q) == me)
        rec.push_back({id_[i], o, nullptr, static_cast<std::uint32_t>(i)});
      else if (started_)  // (the first cut: every domain holds every grain and serves itself)
        pack(out_[q], i, o);
    }
    if (started_ && o != me) {
      ++stats_.migrated;
      if (!full && !share_face<D>(regions_[static_cast<std::size_t>(me)], regions_[static_cast<std::size_t>(o)]))
        ++stats_.migrated_far;
    }
  }
  t_.alltoallv(out_, in_);
  // The new grains in ascending id, their pairs' rows in the new indices.
  for (const auto& m : in_)
    for (const double* a = m.data(); a < m.data() + m.size();) {
      rec.push_back({static_cast<std::uint32_t>(a[0]), static_cast<int>(a[1]), a, 0});
      const double* b = a + 2 + particle_doubles<D> + whs + 1;
      const auto m_pairs = static_cast<std::size_t>(*b++);
      a = b + m_pairs * (1 + hs);
    }
  std::sort(rec.begin(), rec.end(), [](const Source& x, const Source& y) { return x.id < y.id; });
  const std::size_t cnt = rec.size();
  std::vector<std::int32_t>& now = now_;
  now.assign(n_, -1);
  for (std::size_t a = 0; a < cnt; ++a) now[rec[a].id] = static_cast<std::int32_t>(a);
  Particles<D>& np = np_;
  clear_particles(np);
  std::vector<double>& nwh = nwh_;
  std::vector<std::uint8_t>& nwa = nwa_;
  nwh.clear();
  nwa.clear();
  std::vector<int> owner(cnt);
  PairListT<D>& nl = nl_;
  nl.history_stride = hs;
  nl.row.assign(cnt + 1, 0);
  nl.partner.clear();
  nl.history_old.clear();
  for (std::size_t a = 0; a < cnt; ++a) {
    owner[a] = rec[a].owner;
    if (!rec[a].record) {
      const std::size_t i = rec[a].here;
      append_particle(np, p, i);
      nwh.insert(nwh.end(), s.wall_history_of(i), s.wall_history_of(i) + whs);
      nwa.push_back(wa[i]);
      for (std::uint32_t k = ol.row[i]; k < ol.row[i + 1]; ++k) {
        const std::int32_t j = now[id_[ol.partner[k]]];
        if (j < 0) continue;
        nl.partner.push_back(static_cast<std::uint32_t>(j));
        nl.history_old.insert(nl.history_old.end(), ol.history_old.begin() + static_cast<long>(hs * k),
                              ol.history_old.begin() + static_cast<long>(hs * (k + 1)));
      }
      nl.row[a + 1] = static_cast<std::uint32_t>(nl.partner.size());
      continue;
    }
    const double* b = rec[a].record + 2;
    get_particle(b, np);
    nwh.insert(nwh.end(), b, b + whs);
    b += whs;
    nwa.push_back(static_cast<std::uint8_t>(*b++));
    const auto m_pairs = static_cast<std::size_t>(*b++);
    for (std::size_t k = 0; k < m_pairs; ++k, b += 1 + hs) {
      const std::int32_t j = now[static_cast<std::size_t>(b[0])];
      if (j < 0) continue;  // not held here: the pair does not concern this domain
      nl.partner.push_back(static_cast<std::uint32_t>(j));
      nl.history_old.insert(nl.history_old.end(), b + 1, b + 1 + hs);
    }
    nl.row[a + 1] = static_cast<std::uint32_t>(nl.partner.size());
  }
  s.replace_particles(np, nwh, nwa, nl);  // swaps: the old buffers come back for the next time
  id_.resize(cnt);
  for (std::size_t a = 0; a < cnt; ++a) id_[a] = rec[a].id;
  local_.swap(now);
  owned_.assign(cnt, 0);
  for (auto& v : send_) v.clear();
  for (auto& v : recv_) v.clear();
  stats_.ghosts = 0;
  const auto& q = s.particles();
  for (std::size_t a = 0; a < cnt; ++a) {
    if (owner[a] != me) {
      recv_[static_cast<std::size_t>(owner[a])].push_back(static_cast<std::uint32_t>(a));
      ++stats_.ghosts;
      continue;
    }
    owned_[a] = 1;
    for (std::size_t r = 0; r < ur; ++r)
      if (static_cast<int>(r) != me && needed_on(q.x[a], q.radius[a], is_large_[id_[a]], r))
        send_[r].push_back(static_cast<std::uint32_t>(a));
  }
  stats_.owned = cnt - stats_.ghosts;
  stats_.ghost_doubles = stats_.ghosts * static_cast<std::size_t>(2 * D + rot_dofs<D>);
  ++stats_.rebuilds;
  // Rebalance: the largest owned count against the mean.
  double counts[2] = {static_cast<double>(stats_.owned), -static_cast<double>(stats_.owned)};
  t_.allreduce_max(counts, 2);
  const double mean = static_cast<double>(n_) / static_cast<double>(ranks);
  stats_.imbalance = counts[0] / mean;
  if (!full && stats_.imbalance > 1.0 + rebalance_) {
    ++stats_.rebalances;
    recut_ = true;
    started_ = true;
    redistribute(s);
  }
}

template <int D>
Particles<D> Domain<D>::gather() {
  const auto& p = sim_->particles();
  std::vector<std::vector<double>> out(static_cast<std::size_t>(t_.size())), in;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (owned_[i]) {
      out[0].push_back(static_cast<double>(id_[i]));
      put_particle(out[0], p, i);
    }
  t_.alltoallv(out, in);
  Particles<D> all;
  if (t_.rank() != 0) return all;
  std::vector<const double*> at(n_, nullptr);
  for (const auto& m : in)
    for (const double* a = m.data(); a < m.data() + m.size();) {
      at[static_cast<std::size_t>(a[0])] = a + 1;
      a += 1 + particle_doubles<D>;
    }
  for (std::size_t g = 0; g < n_; ++g) {
    if (!at[g]) throw std::logic_error("decomposed run: grain " + std::to_string(g) + " has no owner");
    const double* b = at[g];
    get_particle(b, all);
  }
  return all;
}

// Per owned grain: id, particle, reference position, wall histories, wall contact bits, wall
// forces, the number of its pairs (its row of the half list: partners of higher id), and per
// pair: the partner's id, the history, active, sliding, fn, ft2 [, force].
template <int D>
void Domain<D>::gather_into(SimulationT<D>* view) {
  SimulationT<D>& s = *sim_;
  s.require_current("a decomposed run's gather");
  const auto& p = s.particles();
  const auto& ref = s.reference_positions();
  const auto& wa = s.wall_contacts();
  const PairListT<D>& l = s.pairs();
  const std::size_t hs = l.history_stride;
  const std::size_t whs = s.law().wall_history_stride() * SimulationT<D>::walls;
  const std::size_t wfs = static_cast<std::size_t>(D) * SimulationT<D>::walls;
  const bool forces = l.force.size() == l.slots();  // the same on every domain (one config)
  const std::size_t per_pair = 1 + hs + 4 + (forces ? D : 0);
  const std::size_t per_grain = 1 + particle_doubles<D> + D + whs + 1 + wfs;
  std::vector<std::vector<double>> out(static_cast<std::size_t>(t_.size())), in;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!owned_[i]) continue;
    auto& b = out[0];
    b.push_back(static_cast<double>(id_[i]));
    put_particle(b, p, i);
    put(b, ref[i]);
    b.insert(b.end(), s.wall_history_of(i), s.wall_history_of(i) + whs);
    b.push_back(static_cast<double>(wa[i]));
    b.insert(b.end(), s.wall_force_of(i), s.wall_force_of(i) + wfs);
    b.push_back(static_cast<double>(l.row[i + 1] - l.row[i]));
    for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) {
      b.push_back(static_cast<double>(id_[l.partner[k]]));
      b.insert(b.end(), l.history_old.begin() + static_cast<long>(hs * k),
               l.history_old.begin() + static_cast<long>(hs * (k + 1)));
      b.push_back(static_cast<double>(l.active[k]));
      b.push_back(static_cast<double>(l.sliding[k]));
      b.push_back(l.fn[k]);
      b.push_back(l.ft2[k]);
      if (forces) put(b, l.force[k]);
    }
  }
  t_.alltoallv(out, in);
  if (t_.rank() != 0) return;
  std::vector<const double*> at(n_, nullptr);
  for (const auto& m : in)
    for (const double* a = m.data(); a < m.data() + m.size();) {
      at[static_cast<std::size_t>(a[0])] = a + 1;
      const double* b = a + per_grain;
      const auto m_pairs = static_cast<std::size_t>(*b++);
      a = b + m_pairs * per_pair;
    }
  Particles<D> all;
  std::vector<Vec<D>> x_ref(n_);
  std::vector<double> wall_h, wall_f, hist, fn, ft2;
  std::vector<std::uint32_t> row(n_ + 1, 0), partner;
  std::vector<std::uint8_t> wall_a, active, sliding;
  std::vector<Vec<D>> force;
  for (std::size_t g = 0; g < n_; ++g) {
    if (!at[g]) throw std::logic_error("decomposed run: grain " + std::to_string(g) + " has no owner");
    const double* b = at[g];
    get_particle(b, all);
    get(b, x_ref[g]);
    wall_h.insert(wall_h.end(), b, b + whs);
    b += whs;
    wall_a.push_back(static_cast<std::uint8_t>(*b++));
    wall_f.insert(wall_f.end(), b, b + wfs);
    b += wfs;
    const auto m_pairs = static_cast<std::size_t>(*b++);
    for (std::size_t k = 0; k < m_pairs; ++k) {
      partner.push_back(static_cast<std::uint32_t>(*b++));
      hist.insert(hist.end(), b, b + hs);
      b += hs;
      active.push_back(static_cast<std::uint8_t>(*b++));
      sliding.push_back(static_cast<std::uint8_t>(*b++));
      fn.push_back(*b++);
      ft2.push_back(*b++);
      if (forces) {
        force.emplace_back();
        get(b, force.back());
      }
    }
    row[g + 1] = static_cast<std::uint32_t>(partner.size());
  }
  view->particles_mut() = std::move(all);
  view->wall_contacts_mut() = std::move(wall_a);
  view->restore(std::move(row), std::move(partner), std::move(hist), {}, std::move(x_ref), s.dynamic_state());
  PairListT<D>& vl = view->pair_list_mut();
  vl.active = std::move(active);
  vl.sliding = std::move(sliding);
  vl.fn = std::move(fn);
  vl.ft2 = std::move(ft2);
  if (vl.force.size() != force.size() && !vl.force.empty())
    throw std::logic_error("decomposed run: the view keeps slot forces, the domains do not");
  vl.force = std::move(force);
  view->set_wall_state(wall_h, &wall_f);
}

template <int D>
void Domain<D>::gather_motion_into(SimulationT<D>* view) {
  SimulationT<D>& s = *sim_;
  s.require_current("a decomposed run's gather");
  const auto& p = s.particles();
  std::vector<std::vector<double>> out(static_cast<std::size_t>(t_.size())), in;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (owned_[i]) {
      out[0].push_back(static_cast<double>(id_[i]));
      put(out[0], p.x[i]);
      put(out[0], p.v[i]);
    }
  t_.alltoallv(out, in);
  if (t_.rank() != 0) return;
  auto& all = view->particles_mut();
  std::size_t seen = 0;
  for (const auto& m : in)
    for (const double* a = m.data(); a < m.data() + m.size(); ++seen) {
      const auto g = static_cast<std::size_t>(*a++);
      get(a, all.x[g]);
      get(a, all.v[g]);
    }
  if (seen != n_)
    throw std::logic_error("decomposed run: " + std::to_string(seen) + " grains owned, not " + std::to_string(n_));
  view->dynamic_state() = s.dynamic_state();
}

template <int D>
std::pair<std::size_t, std::size_t> Domain<D>::owned_contacts() const {
  const PairListT<D>& l = sim_->pairs();
  const auto& wa = sim_->wall_contacts();
  std::size_t pairs = 0, walls = 0;
  for (std::size_t i = 0; i < owned_.size(); ++i) {
    if (!owned_[i]) continue;
    if (l.active.size() == l.slots())
      for (std::uint32_t k = l.row[i]; k < l.row[i + 1]; ++k) pairs += l.active[k];
    walls += static_cast<std::size_t>(__builtin_popcount(wa[i]));
  }
  return {pairs, walls};
}

template <int D>
std::uint64_t Domain<D>::state_hash() {
  const Particles<D> all = gather();
  return t_.rank() == 0 ? particle_state_hash(all) : 0;
}

// --- R domains as threads ---

template <int D>
class DomainRun<D>::Memory {
 public:
  explicit Memory(int ranks)
      : bar(ranks),
        box(static_cast<std::size_t>(ranks)),
        mail(static_cast<std::size_t>(ranks), std::vector<std::vector<double>>(static_cast<std::size_t>(ranks))) {}
  void sync() {
    bar.arrive_and_wait();
    if (failed.load()) throw Aborted{};
  }
  struct Aborted {};
  std::barrier<> bar;
  std::atomic<bool> failed{false};
  std::vector<std::vector<double>> box;                // per rank: its values to reduce
  std::vector<std::vector<std::vector<double>>> mail;  // mail[to][from]
};

namespace {

template <class Mem>
class MemoryTransport final : public Transport {
 public:
  MemoryTransport(Mem& m, int rank, int size) : m_(m), rank_(rank), size_(size) {}
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void alltoallv(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) override {
    const auto me = static_cast<std::size_t>(rank_);
    for (std::size_t q = 0; q < send.size(); ++q) m_.mail[q][me] = send[q];
    m_.sync();
    recv.resize(static_cast<std::size_t>(size_));
    for (std::size_t r = 0; r < recv.size(); ++r) {
      recv[r].swap(m_.mail[me][r]);
      m_.mail[me][r].clear();
    }
    m_.sync();
  }
  void allreduce_max(double* v, int n) override {
    m_.box[static_cast<std::size_t>(rank_)].assign(v, v + n);
    m_.sync();
    for (int r = 0; r < size_; ++r)
      for (int c = 0; c < n; ++c)
        v[c] = std::max(v[c], m_.box[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)]);
    m_.sync();
  }

 private:
  Mem& m_;
  int rank_, size_;
};

}  // namespace

template <int D>
DomainRun<D>::DomainRun(const Config& cfg, const Particles<D>& all, int ranks) {
  if (ranks < 1)
    throw InputError(cfg.source + ": a decomposed run needs at least 1 domain, got " + std::to_string(ranks));
  mem_ = std::make_shared<Memory>(ranks);
  for (int r = 0; r < ranks; ++r) ends_.push_back(std::make_unique<MemoryTransport<Memory>>(*mem_, r, ranks));
  for (int r = 0; r < ranks; ++r)
    dom_.push_back(std::make_unique<Domain<D>>(cfg, all, *ends_[static_cast<std::size_t>(r)]));
  on_all([](Domain<D>& d) { d.start(); });
}

template <int D>
DomainRun<D>::~DomainRun() = default;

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
      } catch (const typename Memory::Aborted&) {
        mem_->bar.arrive_and_drop();
      } catch (...) {
        {
          std::lock_guard<std::mutex> lock(m);
          if (!first) first = std::current_exception();
        }
        mem_->failed = true;
        mem_->bar.arrive_and_drop();
      }
    });
  for (auto& t : threads) t.join();
  if (first) std::rethrow_exception(first);
}

template <int D>
void DomainRun<D>::run(long steps) {
  on_all([steps](Domain<D>& d) { d.run(steps); });
}

template <int D>
std::uint64_t DomainRun<D>::state_hash() {
  on_all([this](Domain<D>& d) {
    const std::uint64_t h = d.state_hash();
    if (&d == dom_.front().get()) hash_ = h;
  });
  return hash_;
}

template class Domain<2>;
template class Domain<3>;
template class DomainRun<2>;
template class DomainRun<3>;

}  // namespace grainflow
