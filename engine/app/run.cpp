// The run loop of `grainflow run` / `grainflow resume`.
#include "engine/app/run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <new>
#include <sstream>
#include <vector>

#include "engine/app/run_dir.hpp"
#include "engine/app/run_outputs.hpp"
#include "engine/app/stop_signals.hpp"
#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/stop.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/frame_output.hpp"
#include "engine/io/setup.hpp"
#include "engine/io/text_output.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow {
namespace {

namespace fs = std::filesystem;

volatile std::sig_atomic_t& g_stop_signal = stop_signal_flag();  // engine/core/stop.hpp

// Progress and notes on stderr; stops quietly once stderr is gone (a closed pipe).
class Log {
 public:
  explicit Log(bool quiet) : quiet_(quiet) {}
  bool on() const { return !quiet_ && ok_; }
  void line(const std::string& text) {
    if (!on()) return;
    ok_ = std::fprintf(stderr, "%s\n", text.c_str()) >= 0 && std::fflush(stderr) == 0;
  }

 private:
  bool quiet_, ok_ = true;
};

// Memory of a run: particles (state, derivatives, properties), the pair list with its history
// and per-slot results (about 6 candidates per grain in 2D, ~8 in 3D), wall contacts, outputs.
// 2D: 592 MiB measured for 10^6 disks (docs/bench/memory.md, Gear, 2 threads, no frames). 3D:
// what the run keeps (session 11, peak RSS of the settled bed, 20 steps; docs/bench/peer_3d.md):
// 804 B per sphere at 10^6 (1 thread, Verlet, no budget, no frames); at 10^5 the energy budget
// added 390, Gear's derivatives 160, VTK frames 1380 (a frame's copies and its writer's, and the
// slot forces that frames read); a second thread 32 B at 10^6 (session 12: the tiles' crossings
// and U; docs/bench/memory_3d.md). Each term is rounded up: the estimate errs high.
constexpr double bytes_per_grain_2d = 700.0;
double bytes_per_grain(const Config& c) {
  if (c.simulation.dimension != 3) return bytes_per_grain_2d;
  double b = 1000.0;
  if (c.parallel.threads > 1) b += 100.0;  // the tiles' crossings (SimulationT::tile_forces)
  if (c.simulation.energy_budget) b += 700.0;
  if (c.simulation.integrator == IntegratorKind::gear) b += 200.0;
  if (c.output.vtk) b += 1600.0;
  return b;
}
constexpr double bytes_fixed = 64.0 * 1024 * 1024;

std::uint64_t available_memory() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  return 0;  // unknown: no limit from the machine
}

std::string mib(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.0f MiB", bytes / (1024.0 * 1024.0));
  return buf;
}

// Grains a configuration asks for, before anything is allocated (a particle file: its lines, an
// upper bound on its rows, counted in 1 MiB reads: about 0.1 s for 10^6 rows). The file's size
// over the shortest row ("x,y,r\n", 8 bytes) erred 25x high for a 3D file written with 17
// digits: 10^6 spheres (220 MB) were refused on a 24 GiB machine as needing 100 GiB.
double requested_grains(const Config& c) {
  if (c.particles.file.empty())
    return static_cast<double>(c.particles.count) + (c.particles.intruder_factor > 0 ? 1 : 0);
  std::error_code ec;
  if (!fs::is_regular_file(c.particles.file, ec)) return 0.0;  // (/dev/zero, a FIFO: the reader reports it)
  std::ifstream in(c.particles.file, std::ios::binary);
  if (!in) return 0.0;
  std::vector<char> buf(1 << 20);
  double lines = 1.0;  // a last row without its newline
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    lines += static_cast<double>(std::count(buf.data(), buf.data() + in.gcount(), '\n'));
  }
  return lines;
}

void check_memory(double grains, const Config& c, std::uint64_t max_memory, const std::string& what) {
  const double need = bytes_fixed + grains * bytes_per_grain(c);
  const std::uint64_t limit = max_memory ? max_memory : available_memory();
  if (limit > 0 && need > static_cast<double>(limit))
    throw InputError(what + ": the run needs about " + mib(need) + ", more than the " +
                     mib(static_cast<double>(limit)) + (max_memory ? " of --max-memory" : " of memory available") +
                     " (a smaller run, or --max-memory to set the limit)");
}

// The last step of a trace (for the message of a run that never checkpointed).
long trace_last_step(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  long last = -1;
  while (std::getline(in, line))
    if (!line.empty() && line[0] >= '0' && line[0] <= '9') last = std::strtol(line.c_str(), nullptr, 10);
  return last;
}

// The newest valid checkpoint, falling back to older ones with a warning naming what is wrong.
template <int D>
struct Resumed {
  std::unique_ptr<SimulationT<D>> sim;
  std::string path, run_id;
};

template <int D>
Resumed<D> load_for_resume(const std::string& dir, const RunRequest& req, Log& log) {
  const auto all = io::list_checkpoints(dir);
  if (all.empty()) {
    const std::string trace = dir + "/trace.csv";
    if (fs::exists(trace))
      throw CheckpointError(dir + ": the run stopped before its first checkpoint (trace.csv reaches step " +
                            std::to_string(trace_last_step(trace)) +
                            "): nothing to resume; run it again (with --overwrite), with output.checkpoint_every "
                            "or output.checkpoint_interval for checkpoints");
    throw CheckpointError(dir + ": no checkpoint to resume from (set output.checkpoint_every)");
  }
  std::string errors;
  for (const auto& path : all) {
    Resumed<D> r;
    try {
      r.sim = io::read_checkpoint_d<D>(path, req.overrides, &r.run_id, req.origins);
    } catch (const CheckpointError& e) {
      errors += std::string(errors.empty() ? "" : "; ") + e.what();
      continue;
    }
    if (!errors.empty()) log.line("grainflow: warning: skipped " + errors + "; resuming from " + path);
    r.path = path;
    return r;
  }
  throw CheckpointError("no valid checkpoint in " + dir + ": " + errors);
}

// Sets up the simulation of a request (new, or resumed from DIR's newest valid checkpoint)
// without touching the directory except for its lock.
template <int D>
struct Prepared {
  std::unique_ptr<RunDirectory> rd;
  std::unique_ptr<SimulationT<D>> sim;
  std::string run_id, resumed_from;
};

template <int D>
Prepared<D> prepare(const RunRequest& req, std::string& stage, Log& log) {
  Prepared<D> pr;
  const std::string& dir = req.out_dir;
  // 1. Everything that can be wrong with the input is found before the directory is touched.
  if (req.resume) {
    if (!fs::is_directory(dir)) throw CheckpointError(dir + ": no such run directory (nothing to resume)");
    stage = "locking the run directory";
    pr.rd = std::make_unique<RunDirectory>(dir);
    stage = "reading the checkpoint";
    Resumed<D> r = load_for_resume<D>(dir, req, log);
    pr.sim = std::move(r.sim);
    pr.run_id = r.run_id.empty() || r.run_id.find('-') != std::string::npos ? new_run_id() : r.run_id;
    pr.resumed_from = r.path;
    const std::string trace_id = trace_run_id(dir + "/trace.csv");
    if (!trace_id.empty() && !r.run_id.empty() && trace_id != r.run_id)
      throw InputError(dir + "/trace.csv belongs to run " + trace_id + ", the checkpoint " + r.path + " to run " +
                       r.run_id + ": two runs are mixed in " + dir + " (start a new run with --overwrite)");
  } else {
    stage = "checking the memory";
    check_memory(requested_grains(req.config), req.config, req.max_memory,
                 req.config.source + ": key 'particles." + (req.config.particles.file.empty() ? "count" : "file") +
                     "' = " +
                     (req.config.particles.file.empty() ? std::to_string(req.config.particles.count)
                                                        : req.config.particles.file));
    stage = "setting up the particles";
    Particles<D> particles = make_particles_d<D>(req.config);
    validate_particles(particles, req.config);
    stage = "setting up the simulation";
    pr.sim = std::make_unique<SimulationT<D>>(req.config, std::move(particles));
  }
  if (g_stop_signal)  // a signal during set-up: stop before anything is written
    throw Error(exit_interrupted,
                std::string("stopped by signal ") + signal_name(g_stop_signal) + " during set-up; nothing was written");
  check_cadences(*pr.sim);
  return pr;
}

// What a run writes besides stepping (see run.hpp), for D dimensions.
template <int D>
struct SessionImpl final : RunSession::Impl {
  SessionImpl(const RunRequest& rq, SimulationT<D>& s, std::unique_ptr<RunDirectory> d, std::string id,
              std::string from)
      : req(rq),
        sim(s),
        rd(std::move(d)),
        resumed_from(std::move(from)),
        dir(rq.out_dir),
        out_log(rq.quiet || s.config().simulation.quiet),
        frames(s.config().output, s.box().shaking, s.time()),
        checkpoints(s.config().output, s.time()) {
    run_id = std::move(id);
  }

  const RunRequest req;
  SimulationT<D>& sim;
  std::unique_ptr<RunDirectory> rd;
  std::string resumed_from;
  std::string dir;
  Log out_log;
  FrameClock frames;
  CheckpointClock checkpoints;
  std::unique_ptr<io::TraceWriter> trace;
  std::unique_ptr<io::StrobeWriter> strobe_out;
  std::unique_ptr<io::FrameOutput> frame_out;
  long last_frame_step = -1, checkpointed_step = -1, first_step = 0, target = -1;
  std::chrono::steady_clock::time_point t_start, t_last_progress;
  bool finished = false;

  void open(std::string& stage);
  int after_step() override;
  bool reads_state_after(long s) const override;
  int finish(int exit_code) override;
  void submit_frame() {
    frame_out->submit(io::make_frame(sim));
    last_frame_step = sim.step_count();
  }
  // A checkpoint is taken only when every frame before it is on disk, so a run killed after it
  // resumes with a complete series: wait for the frame writer, then start a new one.
  void checkpoint() {
    if (frame_out) {
      frame_out->finish();
      frame_out = io::make_frame_output(dir, sim.config().output, true, sim.time());
    }
    trace->sync();
    if (strobe_out) strobe_out->sync();
    io::write_checkpoint(dir, sim, run_id);
    checkpointed_step = sim.step_count();
  }
  // The settled bed (printed once, as the shaking starts) and the strobe rows.
  void observe_strobe() {
    if (sim.measure_bed_if_due()) out_log.line(bed_message(sim.bed()));
    StrobeRow row;
    if (sim.sample_strobe(row) && strobe_out) strobe_out->write(row);
  }
};

template <int D>
void SessionImpl<D>::open(std::string& stage) {
  const Config& cfg = sim.config();
  // 2. The directory: ours alone (lock), holding no other run's files.
  if (!rd) {
    stage = "locking the run directory";
    rd = std::make_unique<RunDirectory>(dir);
    const auto others = rd->run_files();
    if (!others.empty()) {
      if (!req.overwrite) {
        std::string list;
        for (std::size_t k = 0; k < others.size() && k < 4; ++k) list += (k ? ", " : "") + others[k];
        if (others.size() > 4) list += ", ...";
        throw InputError("--out " + dir + " holds the files of another run (" + list +
                         "): use --overwrite to replace them, or another --out");
      }
      stage = "removing the old run's files";
      rd->remove_run_files();
    }
    run_id = new_run_id();
  }
  rd->clean_stray();
  std::ostringstream start;
  start << sim.describe() << ", memory~"
        << mib(bytes_fixed + bytes_per_grain(sim.config()) * static_cast<double>(sim.particles().size())) << ", run "
        << run_id;
  out_log.line(start.str());
  if (req.resume) {
    std::ostringstream os;
    os << "grainflow: resuming " << dir << " from " << fs::path(resumed_from).filename().string() << " at step "
       << sim.step_count() << " (t = " << sim.time() << ")";
    if (target >= 0) os << ", to step " << target;
    out_log.line(os.str());
  } else {
    write_file_atomically(dir + "/config.toml", "# grainflow " + std::string(version()) + ", run " + run_id +
                                                    ": the effective configuration (grainflow run this file)\n" +
                                                    config_to_toml(cfg));
  }

  stage = "opening the outputs";
  trace = std::make_unique<io::TraceWriter>(dir + "/trace.csv", req.resume, sim.step_count(), run_id, D);
  if (cfg.observe.strobe_phase >= 0 && sim.derived().omega > 0)
    strobe_out = std::make_unique<io::StrobeWriter>(dir + "/strobe.csv", req.resume, sim.step_count(), run_id);
  // With VTK on, the first and the last state are always frames, besides the cadence.
  const double keep_frames_to =
      req.resume && !cadence_frame_at(cfg.output, sim.box().shaking, sim.step_count(), sim.derived().dt)
          ? sim.time() - 0.5 * sim.derived().dt
          : sim.time();
  frame_out = cfg.output.vtk ? io::make_frame_output(dir, cfg.output, req.resume, keep_frames_to) : nullptr;
  last_frame_step = req.resume ? sim.step_count() : -1;
  checkpointed_step = req.resume ? sim.step_count() : -1;
  if (!req.resume) {
    observe_strobe();
    trace->write(sim.observe());
    if (frame_out) submit_frame();
  }
  stage = "stepping";
  t_start = t_last_progress = std::chrono::steady_clock::now();
  first_step = sim.step_count();
}

// Whether after_step(s) will read the state: the run's end, a trace row, a sampler, a frame or a
// checkpoint due (asked of copies of the clocks, which after_step then asks in the same way), or
// a stop signal (its checkpoint). When not, step s may run fused with the next predict.
template <int D>
bool SessionImpl<D>::reads_state_after(long s) const {
  if (g_stop_signal || s == target || s % sim.config().simulation.trace_every == 0) return true;
  const double t = static_cast<double>(s) * sim.derived().dt;  // as Simulation::step sets it
  if (sim.samples_at(s, t)) return true;
  if (frame_out && FrameClock(frames).due(s, t)) return true;
  return checkpoints.enabled() && CheckpointClock(checkpoints).due(s, t);
}

template <int D>
int SessionImpl<D>::after_step() {
  SessionImpl& m = *this;
  SimulationT<D>& sim = m.sim;
  const Config& cfg = sim.config();
  const long s = sim.step_count();
  std::string guard = sim.check_guards();
  if (!guard.empty()) {
    m.failure = guard;
    return exit_runtime;
  }
  // After the guards: binning a non-finite position would convert it to int.
  if (sim.convection().nx > 0) sim.sample_convection();
  m.observe_strobe();
  if (s % cfg.simulation.trace_every == 0 || s == m.target) m.trace->write(sim.observe());
  if (m.frame_out && m.frames.due(s, sim.time())) m.submit_frame();
  if (m.checkpoints.enabled() && m.checkpoints.due(s, sim.time())) m.checkpoint();
  // (After a fused step the stop waits one step, which runs unfused: reads_state_after.)
  if (g_stop_signal && !sim.ahead()) {
    m.failure = std::string("stopped by signal ") + signal_name(g_stop_signal) + " at step " + std::to_string(s);
    return exit_interrupted;
  }
  if (m.out_log.on() && m.target > 0 && (s & 63) == 0) {
    const auto now = std::chrono::steady_clock::now();
    if (now - m.t_last_progress > std::chrono::seconds(5)) {
      m.t_last_progress = now;
      const double el = std::chrono::duration<double>(now - m.t_start).count();
      const double done = static_cast<double>(s - m.first_step);
      const double rate = done / el;
      char buf[256];
      std::snprintf(buf, sizeof buf, "step %ld/%ld (%.0f%%), %.3g particle-steps/s, %.0f s left", s, m.target,
                    100.0 * static_cast<double>(s) / static_cast<double>(m.target),
                    rate * static_cast<double>(sim.particles().size()), static_cast<double>(m.target - s) / rate);
      m.out_log.line(buf);
    }
  }
  return exit_ok;
}

template <int D>
int SessionImpl<D>::finish(int exit_code) {
  SessionImpl& m = *this;
  if (m.finished) return exit_code;
  m.finished = true;
  SimulationT<D>& sim = m.sim;
  const Config& cfg = sim.config();
  const std::string& dir = m.dir;
  io::RunTiming timing;
  timing.run_id = m.run_id;
  timing.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - m.t_start).count();
  timing.steps_run = sim.step_count() - m.first_step;
  std::string failure = m.failure;
  if (m.frame_out && exit_code == exit_ok && m.last_frame_step != sim.step_count()) m.submit_frame();
  if (m.frame_out) m.frame_out->finish();
  m.trace->sync();
  if (m.strobe_out) m.strobe_out->sync();
  if (exit_code == exit_ok && m.checkpoints.enabled() && m.checkpointed_step != sim.step_count()) {
    // The end state too, so that `resume --steps N` continues a finished run where it stopped.
    io::write_checkpoint(dir, sim, m.run_id);
  } else if (exit_code == exit_interrupted) {
    // After a signal: a checkpoint to continue from.
    try {
      if (m.checkpointed_step != sim.step_count()) io::write_checkpoint(dir, sim, m.run_id);
      failure += "; a checkpoint was written, continue with: grainflow resume " + dir;
    } catch (const std::exception& e) {
      failure += "; could not write a checkpoint: " + std::string(e.what());
    }
  } else if (exit_code == exit_runtime) {
    // The failing state, for inspection, kept apart so that resume starts from the last good one.
    const std::string failed_dir = dir + "/failed";
    if (sim.ahead())
      failure +=
          "; the step ran fused with the next one's predictor, so the state written is that prediction "
          "(parallel.fuse = false keeps the corrected state)";
    try {
      std::error_code ec;
      fs::create_directories(failed_dir, ec);
      io::write_checkpoint(failed_dir, sim, m.run_id);
      failure += "; last state in " + io::list_checkpoints(failed_dir).front();
    } catch (const std::exception& e) {
      failure += "; could not write the last state: " + std::string(e.what());
    }
  }
  if (exit_code != exit_ok) timing.status = exit_code == exit_runtime ? "failed: " + failure : "interrupted";
  if (cfg.output.final_state) io::write_final_state(dir + "/final_state.csv", sim);
  if (sim.convection().nx > 0) io::write_convection(dir, sim);
  if (sim.strobe_field().nx > 0) io::write_strobe_field(dir, sim);
  io::write_summary(dir + "/summary.json", sim, timing);
  if (exit_code == exit_runtime) throw RuntimeGuardError(failure);
  if (exit_code == exit_interrupted) throw Error(exit_interrupted, failure);
  m.out_log.line("grainflow: done, state_hash " + io::hex64(sim.state_hash()) + ", summary in " + dir +
                 "/summary.json");
  return exit_ok;
}

}  // namespace

template <int D>
RunSession::RunSession(const RunRequest& req, SimulationT<D>& sim, long target)
    : RunSession(req, sim, target, nullptr, "", "") {}

template <int D>
RunSession::RunSession(const RunRequest& req, SimulationT<D>& sim, long target, std::unique_ptr<RunDirectory> rd,
                       std::string run_id, std::string resumed_from) {
  auto impl = std::make_unique<SessionImpl<D>>(req, sim, std::move(rd), std::move(run_id), std::move(resumed_from));
  impl->target = target;
  std::string stage;
  impl->open(stage);
  impl_ = std::move(impl);
}

template RunSession::RunSession(const RunRequest&, SimulationT<2>&, long);
template RunSession::RunSession(const RunRequest&, SimulationT<3>&, long);
template RunSession::RunSession(const RunRequest&, SimulationT<2>&, long, std::unique_ptr<RunDirectory>, std::string,
                                std::string);
template RunSession::RunSession(const RunRequest&, SimulationT<3>&, long, std::unique_ptr<RunDirectory>, std::string,
                                std::string);

RunSession::~RunSession() = default;

const std::string& RunSession::run_id() const { return impl_->run_id; }
const std::string& RunSession::failure() const { return impl_->failure; }
int RunSession::after_step() { return impl_->after_step(); }
bool RunSession::reads_state_after(long step) const { return impl_->reads_state_after(step); }
int RunSession::finish(int exit_code) { return impl_->finish(exit_code); }

namespace {

template <int D>
int run_checked(const RunRequest& req, std::string& stage) {
  Log log(req.quiet || req.config.simulation.quiet);
  Prepared<D> pr = prepare<D>(req, stage, log);
  SimulationT<D>& sim = *pr.sim;
  long target = sim.config().simulation.steps;
  if (req.resume && req.extra_steps >= 0) target = sim.step_count() + req.extra_steps;
  if (req.resume && sim.step_count() >= target) {
    // Nothing to run: leave the directory as it is (rewriting the summary from a restored state
    // would lose the contact counts of the last step).
    Log(req.quiet || sim.config().simulation.quiet)
        .line("grainflow: " + req.out_dir + " is at step " + std::to_string(sim.step_count()) + " (target " +
              std::to_string(target) + "): nothing to run; to go on: grainflow resume " + req.out_dir + " --steps N");
    return exit_ok;
  }
  stage = "opening the run directory and its outputs";
  RunSession session(req, sim, target, std::move(pr.rd), pr.run_id, pr.resumed_from);
  stage = "stepping";
  int exit_code = exit_ok;
  while (sim.step_count() < target) {
    sim.step(!session.reads_state_after(sim.step_count() + 1));
    exit_code = session.after_step();
    if (exit_code != exit_ok) break;
  }
  stage = "writing the results";
  return session.finish(exit_code);
}

}  // namespace

int run(const RunRequest& req) {
  StopSignals signals;
  std::string stage = "starting";
  try {
    // The dimension of a new run is its config's; a resumed run's is its newest checkpoint's
    // (a directory without a readable one goes the 2D way, which says what is missing).
    int dim = req.config.simulation.dimension;
    if (req.resume) {
      std::error_code ec;
      const auto all =
          fs::is_directory(req.out_dir, ec) ? io::list_checkpoints(req.out_dir) : std::vector<std::string>{};
      dim = all.empty() ? 2 : io::checkpoint_dimension(all.front());
      if (dim == 0) dim = 2;
    }
    return dim == 3 ? run_checked<3>(req, stage) : run_checked<2>(req, stage);
  } catch (const std::bad_alloc&) {
    throw IoError("out of memory while " + stage + " (see --max-memory and the memory estimate of the start line)");
  }
}

}  // namespace grainflow
