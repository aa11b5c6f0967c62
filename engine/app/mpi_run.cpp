// The MPI backend: one Domain per rank over MPI messages (see mpi_run.hpp).
#include "engine/app/mpi_run.hpp"

#include <mpi.h>

#include <chrono>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <utility>

#include "engine/app/run_dir.hpp"
#include "engine/app/run_outputs.hpp"
#include "engine/app/stop_signals.hpp"
#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/version.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/frame_output.hpp"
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

// The same state under another configuration that differs only in outputs (a checkpoint resumed
// by mpirun): grains, pair list with histories, wall histories, reference positions and
// counters copied, as read_checkpoint restores them, and with `observers` the accumulators of the
// convection and strobe observers.
template <int D>
std::unique_ptr<SimulationT<D>> with_config(const Config& cfg, SimulationT<D>& from, bool observers) {
  auto to = std::make_unique<SimulationT<D>>(cfg, from.particles());
  const auto& f = from.pairs();
  to->wall_contacts_mut() = from.wall_contacts();
  to->restore(f.row, f.partner, f.history_old, from.wall_history(), from.reference_positions(), from.dynamic_state());
  if (observers) {
    to->convection_mut() = from.convection();
    to->strobe_state() = from.strobe_state();
    to->strobe_field_mut() = from.strobe_field();
    to->strobe_positions() = from.strobe_positions();
  }
  return to;
}

template <int D>
int run_d(const RunRequest& req, const MpiSession& mpi) {
  StopSignals signals;
  MpiTransport t(MPI_COMM_WORLD);
  const bool root = mpi.rank() == 0;
  std::unique_ptr<SimulationT<D>> restored;
  std::string run_id, checkpoint_run_id;
  if (req.resume) {
    if (!std::filesystem::is_directory(req.out_dir))
      throw CheckpointError(req.out_dir + ": no such run directory (nothing to resume)");
    restored = read_newest<D>(req, run_id);  // the same file on every rank
    checkpoint_run_id = run_id;
    if (run_id.empty() || run_id.find('-') != std::string::npos) run_id = new_run_id();
  } else {
    run_id = new_run_id();
  }
  // The configuration as run (config.toml, the checkpoints, rank 0's view). Every output is
  // written, the energy budget included: its sums are exact (SimulationT::accumulate_budget),
  // each domain adds its own grains' terms and the domains' sums are added exactly, so the
  // budget is the serial run's bit for bit. (`off` would name an output a decomposed run does
  // not write: none now.)
  Config as_run = restored ? restored->config() : req.config;
  std::vector<std::string> off;
  // The domains' configuration: without the convection and strobe observers, which run on rank
  // 0's view of every grain (the output steps gather it there).
  Config cfg = as_run;
  cfg.observe.convection_nx = cfg.observe.convection_ny = 0;
  cfg.observe.strobe_phase = -1;
  cfg.toml_text = config_to_toml(cfg);
  std::unique_ptr<Domain<D>> domp;
  if (restored) {
    domp = std::make_unique<Domain<D>>(with_config<D>(cfg, *restored, false), t);
  } else {
    Particles<D> all = make_particles_d<D>(cfg);
    validate_particles(all, cfg);
    domp = std::make_unique<Domain<D>>(cfg, all, t);  // the decomposition's input checks: the same on every rank
  }
  Domain<D>& dom = *domp;
  check_cadences(dom.sim());
  const std::size_t n_grains = dom.sim().particles().size();
  const std::string& dir = req.out_dir;
  const long first = dom.sim().step_count();
  long target = cfg.simulation.steps;
  if (req.resume && req.extra_steps >= 0) target = first + req.extra_steps;
  const double dt = dom.sim().derived().dt;
  const bool quiet = req.quiet || cfg.simulation.quiet;
  if (req.resume && first >= target) {  // as the serial run: the directory left as it is
    if (root && !quiet)
      std::cout << "grainflow: " << dir << " is at step " << first << " (target " << target
                << "): nothing to run; to go on: grainflow resume " << dir << " --steps N" << std::endl;
    return exit_ok;
  }

  // Rank 0's outputs, as the serial run's (SessionImpl in run.cpp): written from `view`, a
  // simulation of every grain that the output steps gather (Domain::gather_into) and that keeps
  // the observers' accumulators. VTK frames are one gathered piece each, written by the serial
  // FrameOutput, not a parallel .pvtp of one piece per rank: the series and its .pvd are the
  // serial run's, as ParaView opens them today, and a frame step gathers N grains anyway.
  std::unique_ptr<SimulationT<D>> view;
  std::unique_ptr<RunDirectory> rd;
  std::unique_ptr<io::TraceWriter> trace;
  std::unique_ptr<io::StrobeWriter> strobe_out;
  std::unique_ptr<io::FrameOutput> frame_out;
  long last_frame_step = req.resume ? first : -1, checkpointed = req.resume ? first : -1;
  auto submit_frame = [&] {
    frame_out->submit(io::make_frame(*view));
    last_frame_step = view->step_count();
  };
  auto observe = [&] {  // the samplers (each does nothing when not due), as SessionImpl::after_step
    if (view->convection().nx > 0) view->sample_convection();
    if (view->measure_bed_if_due() && !quiet) std::cout << bed_message(view->bed()) << std::endl;
    StrobeRow row;
    if (view->sample_strobe(row) && strobe_out) strobe_out->write(row);
  };
  // A checkpoint is taken only when every frame before it is on disk (SessionImpl::checkpoint).
  auto checkpoint = [&] {
    if (frame_out) {
      frame_out->finish();
      frame_out = io::make_frame_output(dir, as_run.output, true, view->time());
    }
    trace->sync();
    if (strobe_out) strobe_out->sync();
    io::write_checkpoint(dir, *view, run_id);
  };
  // Runs f on rank 0 and shares its outcome: an error there stops every rank, rank 0 saying it;
  // else every rank returns what f returned.
  // A gather is collective, then rank 0 alone builds the view from what came: a throw there (a
  // bug) must reach the next on_root, which stops every rank, instead of leaving the others in
  // their next collective for ever (found: an internal error in the view hung a 2-rank resume).
  std::exception_ptr root_failure;
  auto gather = [&](auto&& g) {
    try {
      g();
    } catch (...) {
      if (!root) throw;
      root_failure = std::current_exception();
    }
  };
  auto on_root = [&](auto&& f) {
    double red[2] = {0.0, 0.0};  // the error's exit code, f's value
    std::string err;
    if (root) try {
        if (root_failure) std::rethrow_exception(std::exchange(root_failure, nullptr));
        red[1] = f();
      } catch (const Error& e) {
        red[0] = static_cast<double>(e.code);
        err = e.what();
      } catch (const std::exception& e) {  // (a bug, or out of memory: still one message, every rank stopped)
        red[0] = 1.0;
        err = std::string("internal error on rank 0: ") + e.what();
      }
    t.allreduce_max(red, 2);
    if (red[0] > 0) fail_all(mpi, static_cast<int>(red[0]), err);
    return red[1];
  };
  std::string not_written;
  for (const auto& o : off) not_written += (not_written.empty() ? "" : ", ") + o;
  if (root && !quiet) {
    std::cout << dom.sim().describe() << ", ranks=" << mpi.size() << " (one domain each), run " << run_id << "\n";
    if (req.resume) std::cout << "grainflow: resuming " << dir << " at step " << first << "\n";
    std::cout << "grainflow: a decomposed run writes its outputs from every grain gathered on rank 0 at the output "
                 "steps"
              << (not_written.empty() ? "" : "; not written: " + not_written) << std::endl;
  }
  // The run directory is rank 0's; the others wait for its verdict.
  int status = 0;
  std::string why;
  if (root) {
    try {
      // Before the first cut the domain holds every grain: a new run's view is built as the serial
      // run's simulation (its start contacts for trace row 0 and frame 0), a resumed one from the
      // checkpoint with its observers.
      view = restored ? with_config<D>(as_run, *restored, true)
                      : std::make_unique<SimulationT<D>>(as_run, dom.sim().particles());
      rd = std::make_unique<RunDirectory>(dir);
      if (!req.resume) {
        const auto others = rd->run_files();
        if (!others.empty()) {
          if (!req.overwrite)
            throw InputError("--out " + dir + " holds the files of another run (" + others.front() +
                             "): use --overwrite to replace them, or another --out");
          rd->remove_run_files();
        }
        write_file_atomically(dir + "/config.toml", "# grainflow " + std::string(version()) + ", run " + run_id + " (" +
                                                        std::to_string(mpi.size()) +
                                                        " ranks): the effective configuration\n" +
                                                        config_to_toml(as_run));
      } else {
        const std::string trace_id = trace_run_id(dir + "/trace.csv");
        if (!trace_id.empty() && !checkpoint_run_id.empty() && trace_id != checkpoint_run_id)
          throw InputError(dir + "/trace.csv belongs to run " + trace_id + ", the checkpoint to run " +
                           checkpoint_run_id + ": two runs are mixed in " + dir +
                           " (start a new run with --overwrite)");
      }
      rd->clean_stray();
      trace = std::make_unique<io::TraceWriter>(dir + "/trace.csv", req.resume, first, run_id, D);
      if (as_run.observe.strobe_phase >= 0 && view->derived().omega > 0)
        strobe_out = std::make_unique<io::StrobeWriter>(dir + "/strobe.csv", req.resume, first, run_id);
      const auto& o = as_run.output;
      const double keep_frames_to =
          req.resume && !cadence_frame_at(o, view->box().shaking, first, dt) ? view->time() - 0.5 * dt : view->time();
      frame_out = o.vtk ? io::make_frame_output(dir, o, req.resume, keep_frames_to) : nullptr;
      if (!req.resume) {
        observe();
        trace->write(view->observe());
        if (frame_out) submit_frame();
      }
    } catch (const Error& e) {
      status = e.code;
      why = e.what();
    } catch (const std::exception& e) {
      status = 1;
      why = std::string("internal error on rank 0: ") + e.what();
    }
  }
  MPI_Bcast(&status, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (status) fail_all(mpi, status, why);
  restored.reset();

  // Whether the outputs read the state after step s (SessionImpl::reads_state_after, asked of
  // copies of the clocks): then step s runs unfused and is gathered. Every rank decides alike
  // from the step number and time, and from `sample`, rank 0's samplers' answer for step s.
  const OutputConfig& oc = as_run.output;
  FrameClock frames(oc, dom.sim().box().shaking, dom.sim().time());
  CheckpointClock checkpoints(oc, dom.sim().time());
  const long trace_every = as_run.simulation.trace_every;
  auto reads_state_after = [&](long s, bool sample) {
    if (s == target || s % trace_every == 0 || sample) return true;
    const double ts = static_cast<double>(s) * dt;  // as Simulation::step sets it
    if (oc.vtk && FrameClock(frames).due(s, ts)) return true;
    return checkpoints.enabled() && CheckpointClock(checkpoints).due(s, ts);
  };
  // What rank 0's samplers read after step s (SimulationT::samples_at, which depends on their
  // state, changed only when they sample, at a gathered step): 0 nothing, 1 positions and
  // velocities (the convection grid alone: a light gather), 2 the contacts too (the strobe, the
  // bed measure). Shared with the reduction that follows step s - 1 on every rank: the guards',
  // or at a gathered step the one of its outputs, asked after the samplers ran.
  auto samples_at = [&](long s) {
    if (!root) return 0.0;
    const double ts = static_cast<double>(s) * dt;
    if (view->strobe_due(ts) || view->bed_due(ts)) return 2.0;
    return view->convection_due(s, ts) ? 1.0 : 0.0;
  };
  double sample = samples_at(first + 1);
  t.allreduce_max(&sample, 1);
  dom.start();
  const auto t0 = std::chrono::steady_clock::now();
  auto t_progress = t0;
  // A stop signal (SIGINT, SIGTERM, SIGHUP, SIGPIPE) on any rank, from mpirun forwarding it or
  // from a batch system signalling the ranks, rides on the step's reduction: every rank stops
  // after the same step, with the serial run's checkpoint of it (after a fused step one more
  // step, unfused, as the serial run).
  int stopping = 0;
  long gathered = -1;  // the step the view holds whole (a light gather updates its motion only)
  for (long s = first; s < target; ++s) {
    const long next = s + 1;
    dom.sim().step(next < target && !stopping && !reads_state_after(next, sample > 0));
    if (root && !quiet && (next & 63) == 0) {  // progress, as the serial run's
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
    double red[3] = {g.empty() ? -1.0 : static_cast<double>(mpi.size() - mpi.rank()), samples_at(next + 1),
                     static_cast<double>(stop_requested())};
    t.allreduce_max(red, 3);
    if (red[2] > 0 && !stopping) stopping = static_cast<int>(red[2]);
    if (red[0] > 0) {
      const int first_bad = mpi.size() - static_cast<int>(red[0]);
      int from = -1;
      const std::string msg = to_rank0(t, mpi.rank() == first_bad ? g : std::string(), from);
      fail_all(mpi, exit_runtime, "rank " + std::to_string(from) + ": " + msg);
    }
    // The outputs of this step, in SessionImpl::after_step's order (the clocks asked once a step).
    const double tn = dom.sim().time();
    const double sampled = sample;
    sample = red[1];
    const bool trace_due = next % trace_every == 0 || next == target;
    const bool frame_due = oc.vtk && frames.due(next, tn);
    const bool checkpoint_due = checkpoints.enabled() && checkpoints.due(next, tn);
    const bool full = sampled > 1 || trace_due || frame_due || checkpoint_due;
    if (full || sampled > 0) {
      if (full) {
        gather([&] { dom.gather_into(view.get()); });
        gathered = next;
      } else {
        gather([&] { dom.gather_motion_into(view.get()); });
      }
      sample = on_root([&] {
        observe();
        if (trace_due) trace->write(view->observe());
        if (frame_due && frame_out) submit_frame();
        if (checkpoint_due) checkpoint();
        return samples_at(next + 1);
      });
      if (checkpoint_due) checkpointed = next;
    }
    if (stopping && !dom.sim().ahead()) break;
  }
  const long end_step = dom.sim().step_count();
  if (gathered != end_step && end_step != first)
    gather([&] { dom.gather_into(view.get()); });  // (stopped between outputs)
  // The end (SessionImpl::finish): the last state as a frame, every frame on disk, the end
  // checkpoint (so that resume --steps N goes on from here; after a stop signal always, to go on
  // from). The view holds the end state: the last step wrote a trace row, or it was gathered
  // after a stop (or no step ran).
  on_root([&] {
    if (frame_out && !stopping && last_frame_step != view->step_count()) submit_frame();
    if (frame_out) frame_out->finish();
    trace->sync();
    if (strobe_out) strobe_out->sync();
    if ((checkpoints.enabled() || stopping) && checkpointed != view->step_count())
      io::write_checkpoint(dir, *view, run_id);
    return 0.0;
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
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
  const std::string stopped = stopping ? std::string("stopped by signal ") + signal_name(stopping) + " at step " +
                                             std::to_string(end_step) +
                                             "; a checkpoint was written, continue with: mpirun -np " +
                                             std::to_string(mpi.size()) + " grainflow resume " + dir
                                       : std::string();
  if (!root) return stopping ? exit_interrupted : exit_ok;

  const std::uint64_t hash = view->state_hash();
  if (cfg.output.final_state) io::write_final_state(dir + "/final_state.csv", *view);
  if (view->convection().nx > 0) io::write_convection(dir, *view);
  if (view->strobe_field().nx > 0) io::write_strobe_field(dir, *view);
  nlohmann::json j;
  j["grainflow_version"] = version();
  j["status"] = stopping ? "interrupted" : "ok";
  j["run_id"] = run_id;
  j["config"] = cfg.source;
  j["dimension"] = D;
  j["particles"] = n_grains;
  j["steps"] = end_step;
  j["steps_this_run"] = end_step - first;
  j["dt"] = dom.sim().derived().dt;
  j["simulated_time"] = dom.sim().time();
  j["wall_seconds"] = wall;
  j["particle_steps_per_second"] =
      wall > 0 ? static_cast<double>(n_grains) * static_cast<double>(end_step - first) / wall : 0.0;
  j["ranks"] = mpi.size();
  j["backend"] = to_string(cfg.parallel.backend);
  j["threads_per_rank"] = cfg.parallel.threads;
  j["detector"] = to_string(cfg.simulation.detector);
  j["integrator"] = to_string(cfg.simulation.integrator);
  j["neighbour_rebuilds"] = dom.sim().rebuilds();
  j["fused_steps"] = dom.sim().fused_steps();  // (every rank fuses the same steps)
  // Rank 0's stage seconds (its neighbours stage includes the ghost exchange and the migrations).
  j["stages"] = nlohmann::json::object();
  for (const auto& [name, seconds] : paper_stages(dom.sim().stage_seconds())) j["stages"][name] = seconds;
  j["kinetic_energy"] = view->observe().kinetic;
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
  if (stopping) throw Error(exit_interrupted, stopped);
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
