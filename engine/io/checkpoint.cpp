// Checkpoint format (little-endian, native doubles):
//   v7: magic "GFCKPT01" | u32 version = 7 | u64 payload bytes | 16-byte run id | u32 dimension
//       | payload | u64 FNV-1a of run id + dimension + payload
//   v6: the same with the Hertz-Mindlin history as (elongation, kt) instead of (force, 1/kt)
//       (still read: converted)
//   v5: the same without the particles' material ids (still read: all material 0)
//   v4: the same with the energy budget's four terms (no rolling term) in the dynamic state
//       (still read)
//   v3: the same without the bed's centre-of-mass height in the strobe state (still read)
//   v2: the same without the strobe section of the payload (still read)
//   v1: magic | u32 version = 1 | u64 payload bytes | payload | u64 FNV-1a of payload (still read)
// payload: config TOML | dynamic state | particle arrays | pair list (rows, partners, springs)
//          | wall springs | neighbour reference positions | convection accumulators
//          | v3: strobe state (v4: with the bed's cm height) | strobe field accumulators | positions at the last strobe
#include "engine/io/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/hash.hpp"

namespace grainflow::io {
namespace {

namespace fs = std::filesystem;

class Out {
 public:
  template <class T>
  void pod(const T& v) {
    buf_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    pod<std::uint64_t>(v.size());
    if (!v.empty()) buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  // n elements: v's, or n zeros when v is empty (a dropped array).
  template <class T>
  void vec_n(const std::vector<T>& v, std::size_t n) {
    if (!v.empty() || n == 0) return vec(v);
    pod<std::uint64_t>(n);
    buf_.append(n * sizeof(T), '\0');
  }
  void str(const std::string& s) {
    pod<std::uint64_t>(s.size());
    buf_ += s;
  }
  // count records of `stride` doubles (the layout of a vector of Vec<stride>).
  void records(const std::vector<double>& v, std::size_t stride) {
    pod<std::uint64_t>(stride ? v.size() / stride : 0);
    if (!v.empty()) buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
  }
  std::string& data() { return buf_; }

 private:
  std::string buf_;
};

class In {
 public:
  In(const std::string& b, std::string path) : buf_(b), path_(std::move(path)) {}
  template <class T>
  T pod() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, buf_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  template <class T>
  void vec(std::vector<T>& v, std::size_t expect = static_cast<std::size_t>(-1)) {
    const auto n = pod<std::uint64_t>();
    if (expect != static_cast<std::size_t>(-1) && n != expect)
      throw CheckpointError(path_ + ": inconsistent array length");
    if (n > (buf_.size() - at_) / sizeof(T)) throw CheckpointError(path_ + ": truncated checkpoint payload");
    v.resize(n);
    if (n > 0) std::memcpy(static_cast<void*>(v.data()), buf_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
  }
  // Records of `stride` doubles; expect: their count, when known.
  void records(std::vector<double>& v, std::size_t stride, std::size_t expect = static_cast<std::size_t>(-1)) {
    const auto n = pod<std::uint64_t>();
    if (expect != static_cast<std::size_t>(-1) && n != expect)
      throw CheckpointError(path_ + ": inconsistent array length");
    if (stride == 0 || n > (buf_.size() - at_) / (stride * sizeof(double)))
      throw CheckpointError(path_ + ": truncated checkpoint payload");
    v.resize(n * stride);
    if (n > 0) std::memcpy(v.data(), buf_.data() + at_, n * stride * sizeof(double));
    at_ += n * stride * sizeof(double);
  }
  bool done() const { return at_ == buf_.size(); }
  std::string str() {
    const auto n = pod<std::uint64_t>();
    if (n > buf_.size() - at_) throw CheckpointError(path_ + ": truncated checkpoint payload");
    std::string s = buf_.substr(at_, n);
    at_ += n;
    return s;
  }

 private:
  void need(std::size_t n) const {
    if (at_ + n > buf_.size() || at_ + n < at_) throw CheckpointError(path_ + ": truncated checkpoint payload");
  }
  const std::string& buf_;
  std::string path_;
  std::size_t at_ = 0;
};

std::string shortest(double v) {  // round-trip text, as in config messages
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// checkpoint-000000001234.gfc (12 digits): the step; -1 for any other name (a user's
// checkpoint-mybackup.gfc is not one of ours).
long step_of(const std::string& name) {
  constexpr std::size_t digits = 12;
  if (name.size() != std::strlen("checkpoint-") + digits + 4 || name.rfind("checkpoint-", 0) != 0 ||
      name.substr(name.size() - 4) != ".gfc")
    return -1;
  const std::string num = name.substr(std::strlen("checkpoint-"), digits);
  if (num.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::strtol(num.c_str(), nullptr, 10);
}

constexpr std::size_t header_v1 = sizeof checkpoint_magic + sizeof(std::uint32_t) + sizeof(std::uint64_t);
constexpr std::size_t header_v2 = header_v1 + run_id_length + sizeof(std::uint32_t);  // + run id, dimension

}  // namespace

std::vector<std::string> list_checkpoints(const std::string& dir) {
  std::vector<std::pair<long, std::string>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const long step = step_of(name);
    if (step >= 0) found.emplace_back(step, e.path().string());
  }
  std::sort(found.begin(), found.end(), [](auto& a, auto& b) { return a.first > b.first; });
  std::vector<std::string> out;
  for (auto& f : found) out.push_back(f.second);
  return out;
}

std::string checkpoint_run_id(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[header_v1 + run_id_length];
  if (!in.read(head, sizeof head)) return "";
  if (std::memcmp(head, checkpoint_magic, sizeof checkpoint_magic) != 0) return "";
  std::uint32_t ver;
  std::memcpy(&ver, head + 8, sizeof ver);
  if (ver < 2) return "";
  return std::string(head + header_v1, run_id_length);
}

int checkpoint_dimension(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[header_v2];
  if (!in.read(head, header_v1)) return 0;
  if (std::memcmp(head, checkpoint_magic, sizeof checkpoint_magic) != 0) return 0;
  std::uint32_t ver;
  std::memcpy(&ver, head + 8, sizeof ver);
  if (ver < 2) return 2;  // version 1 was 2D only
  if (!in.read(head + header_v1, header_v2 - header_v1)) return 0;
  std::uint32_t dim;
  std::memcpy(&dim, head + header_v1 + run_id_length, sizeof dim);
  return dim == 2 || dim == 3 ? static_cast<int>(dim) : 0;
}

bool resume_may_change(const std::string& key) {
  static const char* const keys[] = {
      "simulation.steps",     "simulation.trace_every", "simulation.quiet",        "output.every",
      "output.interval",      "output.strobe_phase",    "output.checkpoint_every", "output.checkpoint_interval",
      "parallel.backend",     "parallel.threads",       "parallel.schedule",       "parallel.chunk",
      "parallel.partitioner", "parallel.grain",         "parallel.simd",           "parallel.force_mode",
      "parallel.fuse",        "parallel.rebalance"};
  for (const char* k : keys)
    if (key == k) return true;
  return false;
}

template <int D>
void write_checkpoint(const std::string& dir, SimulationT<D>& sim, const std::string& run_id) {
  sim.require_current("a checkpoint");
  Out o;
  const auto& p = sim.particles();
  o.str(sim.config().toml_text);
  o.str(sim.config().source);
  const DynamicState& st = sim.dynamic_state();
  o.pod(st);
  o.pod<std::uint64_t>(p.size());
  // (A Verlet run holds no d3..d5, q3..q5: written as zeros, the format is unchanged.)
  for (auto* a : {&p.x, &p.v, &p.d2, &p.d3, &p.d4, &p.d5, &p.f}) o.vec_n(*a, p.size());
  for (auto* a : {&p.q, &p.w, &p.q2, &p.q3, &p.q4, &p.q5, &p.tau}) o.vec_n(*a, p.size());
  if constexpr (D == 3) o.vec(p.orientation);  // v4
  for (auto* a : {&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia}) o.vec(*a);
  o.vec(p.type);
  o.vec(p.material);  // v6
  const auto& l = sim.pairs();
  o.vec(l.row);
  o.vec(l.partner);
  // The law's histories, as records of history_stride doubles (for the linear law these bytes
  // are the format-1 spring arrays).
  o.records(l.history_old, l.history_stride);
  o.records(sim.wall_history(), sim.law().wall_history_stride());
  o.vec(sim.reference_positions());
  const auto& f = sim.convection();
  o.vec(f.vx);
  o.vec(f.vy);
  o.vec(f.count);
  {  // field by field: the structs have padding
    const StrobeState& ss = sim.strobe_state();
    const BedStats& b = ss.bed;
    o.pod<std::int64_t>(ss.next);
    o.pod<std::int64_t>(ss.first);
    o.pod<std::uint8_t>(ss.started);
    o.pod<std::uint8_t>(b.valid ? 1 : 0);
    o.pod<std::int64_t>(b.step);
    for (double v : {b.time, b.packing_fraction, b.coordination, b.surface_height, b.kinetic_energy}) o.pod(v);
    o.pod<std::uint64_t>(b.contacts);
    o.pod(b.cm_height);  // v4
  }
  const auto& sf = sim.strobe_field();
  o.vec(sf.vx);
  o.vec(sf.vy);
  o.vec(sf.count);
  o.vec(sim.strobe_positions());

  std::string& payload = o.data();
  std::string file(checkpoint_magic, sizeof checkpoint_magic);
  const std::uint32_t ver = checkpoint_version;
  const std::uint64_t len = payload.size();
  file.append(reinterpret_cast<const char*>(&ver), sizeof ver);
  file.append(reinterpret_cast<const char*>(&len), sizeof len);
  std::string id = run_id.substr(0, run_id_length);
  id.resize(run_id_length, '-');
  file += id;
  const std::uint32_t dim = D;
  file.append(reinterpret_cast<const char*>(&dim), sizeof dim);
  file += payload;
  // The checksum covers the run id, the dimension and the payload.
  const std::uint64_t sum = grainflow::fnv1a(file.data() + header_v1, header_v2 - header_v1 + payload.size());
  file.append(reinterpret_cast<const char*>(&sum), sizeof sum);

  char name[64];
  std::snprintf(name, sizeof name, "checkpoint-%012ld.gfc", st.step);
  write_file_atomically(dir + "/" + name, file);
  // Keep the newest two of this run's; never another run's or a file of another name.
  std::size_t kept = 0;
  for (const auto& p : list_checkpoints(dir)) {
    if (checkpoint_run_id(p) != id) continue;
    if (++kept > 2) std::remove(p.c_str());
  }
}

template <int D>
std::unique_ptr<SimulationT<D>> read_checkpoint_d(const std::string& path, const std::vector<std::string>& overrides,
                                                  std::string* run_id, const std::vector<std::string>& origins) {
  for (std::size_t k = 0; k < overrides.size(); ++k) {
    const std::string& o = overrides[k];
    const std::string key = o.substr(0, o.find('='));
    if (!resume_may_change(key))
      throw InputError((k < origins.size() && !origins[k].empty() ? origins[k] : "--set " + o) + ": cannot change " +
                       key +
                       " on resume (resume may change simulation.steps, simulation.trace_every, the output "
                       "cadences and parallel.*; start a new run for anything else)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError(path + ": cannot open checkpoint");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string file = ss.str();
  if (file.size() < header_v1 + sizeof(std::uint64_t) ||
      std::memcmp(file.data(), checkpoint_magic, sizeof checkpoint_magic) != 0)
    throw CheckpointError(path + ": not a grainflow checkpoint (bad header)");
  std::uint32_t ver;
  std::uint64_t len;
  std::memcpy(&ver, file.data() + 8, sizeof ver);
  std::memcpy(&len, file.data() + 12, sizeof len);
  if (ver < 1 || ver > checkpoint_version)
    throw CheckpointError(path + ": checkpoint format version " + std::to_string(ver) + ", this grainflow reads 1 to " +
                          std::to_string(checkpoint_version));
  const std::size_t head = ver >= 2 ? header_v2 : header_v1;
  if (file.size() < head + sizeof(std::uint64_t)) throw CheckpointError(path + ": truncated checkpoint");
  if (run_id) *run_id = ver >= 2 ? file.substr(header_v1, run_id_length) : "";
  std::uint32_t dim = 2;  // version 1: 2D
  if (ver >= 2) std::memcpy(&dim, file.data() + header_v1 + run_id_length, sizeof dim);
  if (dim != static_cast<std::uint32_t>(D))
    throw CheckpointError(path + ": holds a " + std::to_string(dim) + "D simulation, not " + std::to_string(D) + "D");
  if (file.size() != head + len + sizeof(std::uint64_t)) throw CheckpointError(path + ": truncated checkpoint");
  const std::string payload = file.substr(head, len);
  std::uint64_t sum;
  std::memcpy(&sum, file.data() + head + len, sizeof sum);
  if (sum != (ver >= 2 ? grainflow::fnv1a(file.data() + header_v1, header_v2 - header_v1 + len)
                       : grainflow::fnv1a(payload.data(), payload.size())))
    throw CheckpointError(path + ": checksum mismatch (damaged checkpoint)");

  In r(payload, path);
  const std::string toml = r.str();
  const std::string source = r.str();
  Config cfg;
  try {
    cfg = parse_config(toml, source, overrides, origins);
  } catch (const InputError& e) {
    throw;  // a bad override is an input error, not a damaged checkpoint
  }
  DynamicState st;
  if (ver >= 5) {
    st = r.pod<DynamicState>();
  } else {  // the dynamic state before the rolling term of the energy budget
    struct DynamicStateV4 {
      long step;
      double time;
      long steps_since_rebuild, rebuilds;
      double wall_work, normal_damping, tangential_damping, sliding;
    };
    static_assert(sizeof(DynamicStateV4) == 64, "the v4 layout: 8 eight-byte fields");
    const auto o = r.pod<DynamicStateV4>();
    st.step = o.step;
    st.time = o.time;
    st.steps_since_rebuild = o.steps_since_rebuild;
    st.rebuilds = o.rebuilds;
    st.energy = {o.wall_work, o.normal_damping, o.tangential_damping, o.sliding, 0.0};
  }
  const auto n = r.pod<std::uint64_t>();
  Particles<D> p;
  for (auto* a : {&p.x, &p.v, &p.d2, &p.d3, &p.d4, &p.d5, &p.f}) r.vec(*a, n);
  for (auto* a : {&p.q, &p.w, &p.q2, &p.q3, &p.q4, &p.q5, &p.tau}) r.vec(*a, n);
  if constexpr (D == 3) {
    if (ver >= 4)
      r.vec(p.orientation, n);
    else
      p.orientation.assign(n, {1.0, 0.0, 0.0, 0.0});
  }
  for (auto* a : {&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia}) r.vec(*a, n);
  r.vec(p.type, n);
  if (ver >= 6)
    r.vec(p.material, n);
  else
    p.material.assign(n, 0);
  // Read everything before building the simulation, and check what would be unsafe to run on.
  std::vector<std::uint32_t> row, partner;
  r.vec(row, n + 1);
  r.vec(partner);
  // The history layout of the configured law (a checkpoint of another law fails here).
  const auto model = make_contact_model<D>(cfg.material, Isa::sse2);
  const std::size_t hs = model->history_stride(), wall_hs = model->wall_history_stride();
  std::vector<double> springs, wall_springs;
  std::vector<Vec<D>> x_ref;
  r.records(springs, hs, partner.size());
  r.records(wall_springs, wall_hs, SimulationT<D>::walls * n);
  if (ver < 7) {
    // Hertz-Mindlin kept its spring as (elongation s, kt) before v7, now as (force kt s, 1/kt).
    auto convert = [](double* rec) {
      const double kt = rec[D];
      for (int c = 0; c < D; ++c) rec[c] *= kt;
      rec[D] = kt > 0.0 ? 1.0 / kt : 0.0;
    };
    if (cfg.material.law == LawKind::hertz)
      for (std::size_t k = 0; k < partner.size(); ++k) convert(springs.data() + hs * k);
    for (std::size_t i = 0; i < n; ++i)
      for (int w = 0; w < SimulationT<D>::walls; ++w)
        if (cfg.material.wall_law(w) == LawKind::hertz)
          convert(wall_springs.data() + wall_hs * (SimulationT<D>::walls * i + static_cast<std::size_t>(w)));
  }
  r.vec(x_ref, n);
  std::vector<double> fvx, fvy, fcount;
  r.vec(fvx);
  r.vec(fvy);
  r.vec(fcount);
  StrobeState strobe;
  std::vector<double> svx, svy, scount;
  std::vector<Vec<D>> s_prev;
  if (ver >= 3) {
    strobe.next = r.pod<std::int64_t>();
    strobe.first = r.pod<std::int64_t>();
    strobe.started = r.pod<std::uint8_t>();
    BedStats& b = strobe.bed;
    b.valid = r.pod<std::uint8_t>() != 0;
    b.step = r.pod<std::int64_t>();
    for (double* v : {&b.time, &b.packing_fraction, &b.coordination, &b.surface_height, &b.kinetic_energy})
      *v = r.pod<double>();
    b.contacts = r.pod<std::uint64_t>();
    if (ver >= 4) b.cm_height = r.pod<double>();
    r.vec(svx);
    r.vec(svy);
    r.vec(scount);
    r.vec(s_prev);
    if (!s_prev.empty() && s_prev.size() != n) throw CheckpointError(path + ": inconsistent strobe positions");
    // A format-3 strobe stored floor-frame positions: start the bed-frame field afresh.
    if (ver < 4) s_prev.clear();
  }
  if (!r.done()) throw CheckpointError(path + ": unexpected data after the payload");
  if (n == 0 || row[0] != 0 || row[n] != partner.size()) throw CheckpointError(path + ": inconsistent pair list");
  for (std::size_t i = 0; i < n; ++i) {
    if (row[i + 1] < row[i]) throw CheckpointError(path + ": inconsistent pair list");
    for (std::uint32_t k = row[i]; k < row[i + 1]; ++k)
      if (partner[k] <= i || partner[k] >= n || (k > row[i] && partner[k] <= partner[k - 1]))
        throw CheckpointError(path + ": inconsistent pair list");
  }
  for (std::size_t i = 0; i < n; ++i) {
    bool finite = p.x[i].allFinite() && p.v[i].allFinite();
    if constexpr (D == 2)
      finite = finite && std::isfinite(p.q[i]) && std::isfinite(p.w[i]);
    else
      finite = finite && p.q[i].allFinite() && p.w[i].allFinite();
    if (!finite)
      throw CheckpointError(path + ": particle " + std::to_string(i) +
                            " has a non-finite state (the last state of a failed run?)");
    if (!(p.radius[i] > 0) || static_cast<unsigned>(p.type[i]) > 1)
      throw CheckpointError(path + ": bad particle properties");
    if (p.material[i] >= cfg.material.count())
      throw CheckpointError(path + ": particle " + std::to_string(i) + " has material " +
                            std::to_string(p.material[i]) + ", the configuration defines " +
                            std::to_string(cfg.material.count()));
  }
  const std::size_t cells = static_cast<std::size_t>(cfg.observe.convection_nx > 0 && cfg.observe.convection_ny > 0
                                                         ? cfg.observe.convection_nx * cfg.observe.convection_ny
                                                         : 0);
  if (fvx.size() != fcount.size() || fvy.size() != fcount.size())
    throw CheckpointError(path + ": inconsistent convection field");
  if (fcount.size() != cells)
    throw InputError(cfg.source + ": key 'observe.convection_nx' = " + std::to_string(cfg.observe.convection_nx) +
                     ": the convection grid cannot change on resume (" + path + " holds " +
                     std::to_string(fcount.size()) + " cells, the configuration asks for " + std::to_string(cells) +
                     ")");
  auto sim = std::make_unique<SimulationT<D>>(cfg, std::move(p));
  auto& f = sim->convection_mut();
  f.vx = std::move(fvx);
  f.vy = std::move(fvy);
  f.count = std::move(fcount);
  auto& sf = sim->strobe_field_mut();
  if (ver >= 3) {
    // The strobe grid is the convection grid (checked above) when the strobe is on.
    if (svx.size() != sf.count.size() || svy.size() != sf.count.size() || scount.size() != sf.count.size())
      throw InputError(cfg.source + ": key 'observe.strobe_phase' = " + shortest(cfg.observe.strobe_phase) +
                       ": the strobe field cannot be switched on or off on resume (" + path + " holds " +
                       std::to_string(scount.size()) + " cells)");
    sf.vx = std::move(svx);
    sf.vy = std::move(svy);
    sf.count = std::move(scount);
    sim->strobe_state() = strobe;
    sim->strobe_positions() = std::move(s_prev);
  }
  sim->restore(std::move(row), std::move(partner), std::move(springs), std::move(wall_springs), std::move(x_ref), st);
  return sim;
}

std::unique_ptr<Simulation> read_checkpoint(const std::string& path, const std::vector<std::string>& overrides,
                                            std::string* run_id, const std::vector<std::string>& origins) {
  return read_checkpoint_d<2>(path, overrides, run_id, origins);
}

template void write_checkpoint(const std::string&, SimulationT<2>&, const std::string&);
template void write_checkpoint(const std::string&, SimulationT<3>&, const std::string&);
template std::unique_ptr<SimulationT<2>> read_checkpoint_d<2>(const std::string&, const std::vector<std::string>&,
                                                              std::string*, const std::vector<std::string>&);
template std::unique_ptr<SimulationT<3>> read_checkpoint_d<3>(const std::string&, const std::vector<std::string>&,
                                                              std::string*, const std::vector<std::string>&);

std::unique_ptr<Simulation> load_newest_checkpoint(const std::string& dir, const std::vector<std::string>& overrides) {
  const auto all = list_checkpoints(dir);
  if (all.empty()) throw CheckpointError(dir + ": no checkpoint to resume from (set output.checkpoint_every)");
  std::string errors;
  for (const auto& path : all) {
    try {
      return read_checkpoint(path, overrides);
    } catch (const CheckpointError& e) {
      errors += std::string(errors.empty() ? "" : "; ") + e.what();
    }
  }
  throw CheckpointError("no valid checkpoint in " + dir + ": " + errors);
}

}  // namespace grainflow::io
