// The MPI backend: one Domain per rank over MPI messages (see mpi_run.hpp).
#include "engine/app/mpi_run.hpp"

#include <mpi.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "engine/app/run_dir.hpp"
#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/version.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/setup.hpp"
#include "engine/io/text_output.hpp"
#include "engine/sim/domains.hpp"

namespace grainflow {
namespace {

bool launched_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

class MpiTransport final : public Transport {
 public:
  explicit MpiTransport(MPI_Comm c) : comm_(c) {
    MPI_Comm_rank(c, &rank_);
    MPI_Comm_size(c, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void alltoallv(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) override {
    const auto n = static_cast<std::size_t>(size_);
    sc_.resize(n);
    rc_.resize(n);
    sd_.resize(n);
    rd_.resize(n);
    for (std::size_t q = 0; q < n; ++q) sc_[q] = static_cast<int>(send[q].size());
    MPI_Alltoall(sc_.data(), 1, MPI_INT, rc_.data(), 1, MPI_INT, comm_);
    std::exclusive_scan(sc_.begin(), sc_.end(), sd_.begin(), 0);
    std::exclusive_scan(rc_.begin(), rc_.end(), rd_.begin(), 0);
    out_.resize(static_cast<std::size_t>(sd_[n - 1] + sc_[n - 1]));
    for (std::size_t q = 0; q < n; ++q) std::copy(send[q].begin(), send[q].end(), out_.begin() + sd_[q]);
    in_.resize(static_cast<std::size_t>(rd_[n - 1] + rc_[n - 1]));
    MPI_Alltoallv(out_.data(), sc_.data(), sd_.data(), MPI_DOUBLE, in_.data(), rc_.data(), rd_.data(), MPI_DOUBLE,
                  comm_);
    recv.resize(n);
    for (std::size_t q = 0; q < n; ++q) recv[q].assign(in_.begin() + rd_[q], in_.begin() + rd_[q] + rc_[q]);
  }
  void exchange_sized(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) override {
    reqs_.clear();
    for (std::size_t q = 0; q < recv.size(); ++q)
      if (!recv[q].empty()) {
        reqs_.emplace_back();
        MPI_Irecv(recv[q].data(), static_cast<int>(recv[q].size()), MPI_DOUBLE, static_cast<int>(q), 7, comm_,
                  &reqs_.back());
      }
    for (std::size_t q = 0; q < send.size(); ++q)
      if (!send[q].empty()) {
        reqs_.emplace_back();
        MPI_Isend(send[q].data(), static_cast<int>(send[q].size()), MPI_DOUBLE, static_cast<int>(q), 7, comm_,
                  &reqs_.back());
      }
    MPI_Waitall(static_cast<int>(reqs_.size()), reqs_.data(), MPI_STATUSES_IGNORE);
  }
  void allreduce_max(double* v, int n) override { MPI_Allreduce(MPI_IN_PLACE, v, n, MPI_DOUBLE, MPI_MAX, comm_); }

 private:
  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  std::vector<int> sc_, rc_, sd_, rd_;
  std::vector<double> out_, in_;
  std::vector<MPI_Request> reqs_;
};

// A message of one rank to rank 0 (empty elsewhere), as doubles.
std::string to_rank0(Transport& t, const std::string& mine, int& from) {
  std::vector<std::vector<double>> out(static_cast<std::size_t>(t.size()));
  for (char c : mine) out[0].push_back(static_cast<unsigned char>(c));
  std::vector<std::vector<double>> in;
  t.alltoallv(out, in);
  from = -1;
  std::string s;
  for (std::size_t r = 0; r < in.size() && s.empty(); ++r)
    if (!in[r].empty()) {
      from = static_cast<int>(r);
      for (double c : in[r]) s += static_cast<char>(static_cast<unsigned char>(c));
    }
  return s;
}

// Rank 0 throws what it was given; the others return the same exit code without a word.
[[noreturn]] void fail_all(const MpiSession& mpi, int code, const std::string& what) {
  if (mpi.rank() == 0) throw Error(code, what);
  throw Error(code, "");
}

// The newest valid checkpoint of a run directory, read on every rank.
template <int D>
std::unique_ptr<SimulationT<D>> read_newest(const RunRequest& req, std::string& run_id) {
  const auto all = io::list_checkpoints(req.out_dir);
  if (all.empty()) throw CheckpointError(req.out_dir + ": no checkpoint to resume from (set output.checkpoint_every)");
  std::string errors;
  for (const auto& path : all) {
    try {
      return io::read_checkpoint_d<D>(path, req.overrides, &run_id, req.origins);
    } catch (const CheckpointError& e) {
      errors += std::string(errors.empty() ? "" : "; ") + e.what();
    }
  }
  throw CheckpointError("no valid checkpoint in " + req.out_dir + ": " + errors);
}

// The same state under another configuration that differs only in outputs a decomposed run does
// not write (a serial run's checkpoint resumed by mpirun): grains, pair list with histories, wall
// histories, reference positions and counters copied, as read_checkpoint restores them.
template <int D>
std::unique_ptr<SimulationT<D>> with_config(const Config& cfg, SimulationT<D>& from) {
  auto to = std::make_unique<SimulationT<D>>(cfg, from.particles());
  const auto& f = from.pairs();
  to->restore(f.row, f.partner, f.history_old, from.wall_history(), from.reference_positions(), from.dynamic_state());
  return to;
}

template <int D>
int run_d(const RunRequest& req, const MpiSession& mpi) {
  MpiTransport t(MPI_COMM_WORLD);
  std::unique_ptr<SimulationT<D>> restored;
  std::string run_id;
  if (req.resume) {
    if (!std::filesystem::is_directory(req.out_dir))
      throw CheckpointError(req.out_dir + ": no such run directory (nothing to resume)");
    restored = read_newest<D>(req, run_id);  // the same file on every rank
    if (run_id.empty() || run_id.find('-') != std::string::npos) run_id = new_run_id();
  } else {
    run_id = new_run_id();
  }
  // The outputs a decomposed run does not write yet are switched off, and said so: none of them
  // changes the state (the energy budget and the observers only read it). Its checkpoints record
  // the configuration as run (those outputs off), so that a serial run resumes them as well.
  Config cfg = restored ? restored->config() : req.config;
  std::vector<std::string> off;
  if (cfg.output.vtk) off.push_back("VTK frames (output.vtk)");
  if (cfg.output.checkpoint_interval > 0) off.push_back("time-based checkpoints (output.checkpoint_interval)");
  if (cfg.simulation.energy_budget) off.push_back("the energy budget");
  if (cfg.observe.convection_nx > 0) off.push_back("convection.csv");
  if (cfg.observe.strobe_phase >= 0 || cfg.output.strobe_phase >= 0) off.push_back("strobe.csv");
  off.push_back("trace.csv");
  cfg.output.vtk = false;
  cfg.output.checkpoint_interval = 0;
  cfg.simulation.energy_budget = false;
  cfg.observe.convection_nx = cfg.observe.convection_ny = 0;
  cfg.observe.strobe_phase = cfg.output.strobe_phase = -1;
  cfg.toml_text = config_to_toml(cfg);
  std::unique_ptr<Domain<D>> domp;
  if (restored) {
    // A serial run's checkpoint with those outputs on: the same state under the reduced config.
    if (restored->config().simulation.energy_budget || restored->config().observe.convection_nx > 0 ||
        restored->config().observe.strobe_phase >= 0 || restored->config().output.vtk)
      restored = with_config<D>(cfg, *restored);
    domp = std::make_unique<Domain<D>>(std::move(restored), t);
  } else {
    Particles<D> all = make_particles_d<D>(cfg);
    validate_particles(all, cfg);
    domp = std::make_unique<Domain<D>>(cfg, all, t);  // the decomposition's input checks: the same on every rank
  }
  Domain<D>& dom = *domp;
  const std::size_t n_grains = dom.sim().particles().size();
  // The run directory is rank 0's; the others wait for its verdict.
  int status = 0;
  std::string why;
  std::unique_ptr<RunDirectory> rd;
  if (mpi.rank() == 0) {
    try {
      rd = std::make_unique<RunDirectory>(req.out_dir);
      if (!req.resume) {
        const auto others = rd->run_files();
        if (!others.empty()) {
          if (!req.overwrite)
            throw InputError("--out " + req.out_dir + " holds the files of another run (" + others.front() +
                             "): use --overwrite to replace them, or another --out");
          rd->remove_run_files();
        }
        write_file_atomically(req.out_dir + "/config.toml", "# grainflow " + std::string(version()) + ", run " +
                                                                run_id + " (" + std::to_string(mpi.size()) +
                                                                " ranks): the effective configuration\n" +
                                                                config_to_toml(cfg));
      }
      rd->clean_stray();
    } catch (const Error& e) {
      status = e.code;
      why = e.what();
    }
  }
  MPI_Bcast(&status, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (status) fail_all(mpi, status, why);

  const bool quiet = req.quiet || cfg.simulation.quiet;
  std::string not_written;
  for (const auto& o : off) not_written += (not_written.empty() ? "" : ", ") + o;
  if (mpi.rank() == 0 && !quiet) {  // (before the first cut, while every rank holds every grain)
    std::cout << dom.sim().describe() << ", ranks=" << mpi.size() << " (one domain each), run " << run_id << "\n";
    if (req.resume) std::cout << "grainflow: resuming " << req.out_dir << " at step " << dom.sim().step_count() << "\n";
    std::cout << "grainflow: a decomposed run writes summary.json, final_state.csv and checkpoints; not written: "
              << not_written << std::endl;
  }
  const long first = dom.sim().step_count();
  long target = cfg.simulation.steps;
  if (req.resume && req.extra_steps >= 0) target = first + req.extra_steps;
  const long every = cfg.output.checkpoint_every;
  // A checkpoint: gathered on rank 0, written there, its outcome shared (an I/O error stops all).
  long checkpointed = -1;
  auto checkpoint = [&] {
    const auto view = dom.gather_view();
    double bad = 0.0;
    std::string err;
    if (view) try {
        io::write_checkpoint(req.out_dir, *view, run_id);
      } catch (const Error& e) {
        bad = static_cast<double>(e.code);
        err = e.what();
      }
    t.allreduce_max(&bad, 1);
    if (bad > 0) fail_all(mpi, static_cast<int>(bad), err);
    checkpointed = dom.sim().step_count();
  };
  dom.start();
  const auto t0 = std::chrono::steady_clock::now();
  auto t_progress = t0;
  for (long s = first; s < target; ++s) {
    const long next = s + 1;
    const bool due = every > 0 && next % every == 0;
    dom.sim().step(next < target && !due);
    if (mpi.rank() == 0 && !quiet && (next & 63) == 0) {  // progress, as the serial run's
      const auto now = std::chrono::steady_clock::now();
      if (now - t_progress > std::chrono::seconds(5)) {
        t_progress = now;
        const double rate = static_cast<double>(next - first) / std::chrono::duration<double>(now - t0).count();
        std::cout << "step " << next << "/" << target << " (" << 100 * next / target << "%), "
                  << static_cast<long>(rate * static_cast<double>(n_grains)) << " particle-steps/s, "
                  << static_cast<long>(static_cast<double>(target - next) / rate) << " s left" << std::endl;
      }
    }
    // A guard on any rank stops them all; rank 0 reports the first failing rank's message.
    const std::string g = dom.sim().check_guards();
    double failing = g.empty() ? -1.0 : static_cast<double>(mpi.size() - mpi.rank());
    t.allreduce_max(&failing, 1);
    if (failing > 0) {
      const int first_bad = mpi.size() - static_cast<int>(failing);
      int from = -1;
      const std::string msg = to_rank0(t, mpi.rank() == first_bad ? g : std::string(), from);
      fail_all(mpi, exit_runtime, "rank " + std::to_string(from) + ": " + msg);
    }
    if (due) checkpoint();
  }
  // The end state too (as the serial run), so that resume --steps N goes on from here.
  if (every > 0 && checkpointed != dom.sim().step_count()) checkpoint();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const Particles<D> gathered = dom.gather();
  // Per-rank statistics to rank 0.
  std::vector<std::vector<double>> out(static_cast<std::size_t>(mpi.size()));
  const DomainStats& st = dom.stats();
  out[0] = {static_cast<double>(st.owned),
            static_cast<double>(st.ghosts),
            static_cast<double>(st.migrated),
            static_cast<double>(st.cuts),
            static_cast<double>(st.ghost_doubles),
            static_cast<double>(st.kept),
            static_cast<double>(st.rebalances),
            static_cast<double>(dom.owned_contacts().first),
            static_cast<double>(dom.owned_contacts().second)};
  std::vector<std::vector<double>> per_rank;
  t.alltoallv(out, per_rank);
  if (mpi.rank() != 0) return exit_ok;

  const std::uint64_t hash = particle_state_hash(gathered);
  SimulationT<D> view(cfg, gathered);  // the end state, for final_state.csv and its observables
  view.dynamic_state() = dom.sim().dynamic_state();
  if (cfg.output.final_state) io::write_final_state(req.out_dir + "/final_state.csv", view);
  nlohmann::json j;
  j["grainflow_version"] = version();
  j["status"] = "ok";
  j["run_id"] = run_id;
  j["config"] = cfg.source;
  j["dimension"] = D;
  j["particles"] = gathered.size();
  j["steps"] = target;
  j["steps_this_run"] = target - first;
  j["dt"] = dom.sim().derived().dt;
  j["simulated_time"] = dom.sim().time();
  j["wall_seconds"] = wall;
  j["particle_steps_per_second"] =
      wall > 0 ? static_cast<double>(gathered.size()) * static_cast<double>(target) / wall : 0.0;
  j["ranks"] = mpi.size();
  j["backend"] = to_string(cfg.parallel.backend);
  j["threads_per_rank"] = cfg.parallel.threads;
  j["detector"] = to_string(cfg.simulation.detector);
  j["integrator"] = to_string(cfg.simulation.integrator);
  j["neighbour_rebuilds"] = dom.sim().rebuilds();
  // Rank 0's stage seconds (its neighbours stage includes the ghost exchange and the migrations).
  j["stages"] = nlohmann::json::object();
  for (const auto& [name, seconds] : paper_stages(dom.sim().stage_seconds())) j["stages"][name] = seconds;
  j["kinetic_energy"] = view.observe().kinetic;
  j["collision_time"] = dom.sim().derived().collision_time;
  long contacts = 0, wall_contacts = 0;
  for (const auto& r : per_rank) {
    contacts += static_cast<long>(r[7]);
    wall_contacts += static_cast<long>(r[8]);
  }
  j["contacts"] = contacts;
  j["wall_contacts"] = wall_contacts;
  nlohmann::json d = nlohmann::json::object();
  std::size_t owned = 0, ghosts = 0;
  for (const auto& r : per_rank) {
    d["owned"].push_back(static_cast<long>(r[0]));
    d["ghosts"].push_back(static_cast<long>(r[1]));
    d["ghost_bytes_per_step"].push_back(static_cast<long>(r[4]) * 8);
    owned += static_cast<std::size_t>(r[0]);
    ghosts += static_cast<std::size_t>(r[1]);
  }
  long migrated = 0;
  for (const auto& r : per_rank) migrated += static_cast<long>(r[2]);
  d["cuts"] = static_cast<long>(per_rank[0][3]);
  d["rebuilds_without_migration"] = static_cast<long>(per_rank[0][5]);
  d["rebalances"] = static_cast<long>(per_rank[0][6]);
  d["migrated"] = migrated;
  d["halo_fraction"] = owned ? static_cast<double>(ghosts) / static_cast<double>(owned) : 0.0;
  j["decomposition"] = d;
  j["not_written"] = off;
  j["state_hash"] = io::hex64(hash);
  write_file_atomically(req.out_dir + "/summary.json", j.dump(1) + "\n");
  if (!quiet)
    std::cout << "grainflow: done on " << mpi.size() << " ranks, state_hash " << io::hex64(hash) << ", summary in "
              << req.out_dir << "/summary.json" << std::endl;
  return exit_ok;
}

}  // namespace

MpiSession::MpiSession() {
  if (!launched_by_mpirun()) return;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  active_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (provided < MPI_THREAD_SERIALIZED && rank_ == 0)
    std::cerr << "grainflow: this MPI gives no MPI_THREAD_SERIALIZED; use parallel.backend = \"serial\" per rank\n";
}

MpiSession::~MpiSession() {
  if (active_) MPI_Finalize();
}

int run_decomposed(const RunRequest& req, const MpiSession& mpi) {
  return req.config.simulation.dimension == 3 ? run_d<3>(req, mpi) : run_d<2>(req, mpi);
}

}  // namespace grainflow
