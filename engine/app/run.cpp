// The run loop of `grainflow run` / `grainflow resume`.
#include "engine/app/run.hpp"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "engine/core/errors.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/frame_output.hpp"
#include "engine/io/setup.hpp"
#include "engine/io/text_output.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow {
namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int sig) { g_stop_signal = sig; }

namespace fs = std::filesystem;

// Output cadences in simulated time compare times with this slack, so that a cadence of k dt
// fires on the step it lands on despite rounding (times are step * dt).
constexpr double time_epsilon = 1e-12;

void prepare_out_dir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError("cannot create output directory " + dir + ": " + ec.message());
  const std::string probe = dir + "/.grainflow-write-test";
  std::FILE* f = std::fopen(probe.c_str(), "w");
  if (!f) throw IoError("output directory " + dir + " is not writable");
  std::fclose(f);
  fs::remove(probe, ec);
}

// When to take VTK frames: every N steps, every T of simulated time, or once per shaking
// cycle at a fixed phase (stroboscopic).
class FrameClock {
 public:
  FrameClock(const OutputConfig& o, const Simulation& sim) : o_(o), sim_(sim) {
    // On resume, advance through the same sequence of sums as an uninterrupted run, so the
    // frames come at the same steps.
    next_time_ = o.interval;
    if (o.interval > 0)
      while (next_time_ <= sim.time() + time_epsilon) next_time_ += o.interval;
    last_cycles_ = cycles(sim.time());
  }
  bool enabled() const { return o_.vtk && (o_.every > 0 || o_.interval > 0 || o_.strobe_phase >= 0); }
  bool due() {
    if (!enabled()) return false;
    const long s = sim_.step_count();
    const double t = sim_.time();
    bool take = false;
    if (o_.every > 0 && s % o_.every == 0) take = true;
    if (o_.interval > 0 && t + time_epsilon >= next_time_) {
      take = true;
      while (next_time_ <= t + time_epsilon) next_time_ += o_.interval;
    }
    if (o_.strobe_phase >= 0) {
      const double c = cycles(t);
      if (c >= 0 && std::floor(c - o_.strobe_phase) != std::floor(last_cycles_ - o_.strobe_phase) && last_cycles_ >= 0)
        take = true;
      last_cycles_ = c;
    }
    return take;
  }

 private:
  double cycles(double t) const {
    // In cycles of the sine, so strobe_phase means the same as trace.csv's phase column.
    return sim_.box().shaking.cycles(t);
  }
  const OutputConfig& o_;
  const Simulation& sim_;
  double next_time_ = 0.0;
  double last_cycles_ = -1.0;
};

class CheckpointClock {
 public:
  CheckpointClock(const OutputConfig& o, double t0) : o_(o), next_time_(o.checkpoint_interval) {
    if (o.checkpoint_interval > 0)
      while (next_time_ <= t0 + time_epsilon) next_time_ += o.checkpoint_interval;
  }
  bool due(long step, double t) {
    if (o_.checkpoint_every > 0 && step % o_.checkpoint_every == 0) return true;
    if (o_.checkpoint_interval > 0 && t + time_epsilon >= next_time_) {
      while (next_time_ <= t + time_epsilon) next_time_ += o_.checkpoint_interval;
      return true;
    }
    return false;
  }
  bool enabled() const { return o_.checkpoint_every > 0 || o_.checkpoint_interval > 0; }

 private:
  const OutputConfig& o_;
  double next_time_;
};

// The newest valid checkpoint, falling back to older ones with a warning naming what is wrong
// (io::load_newest_checkpoint without the silence).
std::unique_ptr<Simulation> load_for_resume(const std::string& dir, const std::vector<std::string>& overrides,
                                            bool quiet) {
  const auto all = io::list_checkpoints(dir);
  if (all.empty()) return io::load_newest_checkpoint(dir, overrides);  // throws "no checkpoint"
  std::string errors;
  for (const auto& path : all) {
    std::unique_ptr<Simulation> sim;
    try {
      sim = io::read_checkpoint(path, overrides);
    } catch (const CheckpointError& e) {
      errors += std::string(errors.empty() ? "" : "; ") + e.what();
      continue;
    }
    if (!errors.empty() && !quiet)
      std::cerr << "grainflow: warning: skipped " << errors << "; resuming from " << path << "\n";
    return sim;
  }
  throw CheckpointError("no valid checkpoint in " + dir + ": " + errors);
}

}  // namespace

int run(const RunRequest& req) {
  // 1. Everything that can be wrong with the input is found before the directory is touched.
  std::unique_ptr<Simulation> sim;
  const std::string& dir = req.out_dir;
  if (req.resume) {
    sim = load_for_resume(dir, req.overrides, req.quiet);  // throws CheckpointError
  } else {
    Particles<2> particles = make_particles(req.config);
    validate_particles(particles, req.config);
    sim = std::make_unique<Simulation>(req.config, std::move(particles));
  }
  const Config& cfg = sim->config();
  const bool quiet = req.quiet || cfg.simulation.quiet;
  long target = cfg.simulation.steps;
  if (req.resume && req.extra_steps >= 0) target = sim->step_count() + req.extra_steps;
  if (req.resume && sim->step_count() >= target) {
    // Nothing to run: leave the directory as it is (rewriting the summary from a restored state
    // would lose the contact counts of the last step).
    if (!quiet)
      std::cerr << "grainflow: " << dir << " is at step " << sim->step_count() << " (target " << target
                << "): nothing to run; to go on: grainflow resume " << dir << " --steps N\n";
    return exit_ok;
  }

  prepare_out_dir(dir);
  if (!quiet) std::cerr << sim->describe() << "\n";

  io::TraceWriter trace(dir + "/trace.csv", req.resume, sim->step_count());
  FrameClock frames(cfg.output, *sim);
  auto frame_out = frames.enabled() ? io::make_frame_output(dir, cfg.output, req.resume, sim->time()) : nullptr;
  CheckpointClock checkpoints(cfg.output, sim->time());

  g_stop_signal = 0;
  auto old_int = std::signal(SIGINT, on_stop_signal);
  auto old_term = std::signal(SIGTERM, on_stop_signal);
  struct RestoreSignals {
    decltype(old_int) a, b;
    ~RestoreSignals() {
      std::signal(SIGINT, a);
      std::signal(SIGTERM, b);
    }
  } restore{old_int, old_term};

  // A checkpoint is taken only when every frame before it is on disk, so a run killed after it
  // resumes with a complete series: wait for the frame writer, then start a new one.
  long checkpointed_step = req.resume ? sim->step_count() : -1;
  auto checkpoint = [&] {
    if (frame_out) {
      frame_out->finish();
      frame_out = io::make_frame_output(dir, cfg.output, true, sim->time());
    }
    trace.sync();
    io::write_checkpoint(dir, *sim);
    checkpointed_step = sim->step_count();
  };

  const long trace_every = cfg.simulation.trace_every;
  if (!req.resume) {
    trace.write(sim->observe());
    if (frame_out) frame_out->submit(io::make_frame(*sim));
  }

  io::RunTiming timing;
  const auto t_start = std::chrono::steady_clock::now();
  auto t_last_progress = t_start;
  const long first_step = sim->step_count();
  int exit_code = exit_ok;
  std::string failure;
  while (sim->step_count() < target) {
    sim->step();
    const long s = sim->step_count();
    std::string guard = sim->check_guards();
    if (!guard.empty()) {
      failure = guard;
      exit_code = exit_runtime;
      break;
    }
    // After the guards: binning a non-finite position would convert it to int.
    if (cfg.observe.convection_nx > 0) sim->sample_convection();
    if (s % trace_every == 0 || s == target) trace.write(sim->observe());
    if (frame_out && frames.due()) frame_out->submit(io::make_frame(*sim));
    if (checkpoints.enabled() && checkpoints.due(s, sim->time())) checkpoint();
    if (g_stop_signal) {
      failure = std::string("stopped by signal ") + (g_stop_signal == SIGINT ? "SIGINT" : "SIGTERM") + " at step " +
                std::to_string(s);
      exit_code = exit_interrupted;
      break;
    }
    if (!quiet && (s & 63) == 0) {
      const auto now = std::chrono::steady_clock::now();
      if (now - t_last_progress > std::chrono::seconds(5)) {
        t_last_progress = now;
        const double el = std::chrono::duration<double>(now - t_start).count();
        const double done = static_cast<double>(s - first_step);
        const double rate = done / el;
        std::fprintf(stderr, "step %ld/%ld (%.0f%%), %.3g particle-steps/s, %.0f s left\n", s, target,
                     100.0 * static_cast<double>(s) / static_cast<double>(target),
                     rate * static_cast<double>(sim->particles().size()), static_cast<double>(target - s) / rate);
      }
    }
  }
  timing.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  timing.steps_run = sim->step_count() - first_step;
  if (frame_out) frame_out->finish();
  trace.sync();
  if (exit_code == exit_ok && checkpoints.enabled() && checkpointed_step != sim->step_count()) {
    // The end state too, so that `resume --steps N` continues a finished run where it stopped.
    io::write_checkpoint(dir, *sim);
  } else if (exit_code == exit_interrupted) {
    // After a signal: a checkpoint to continue from.
    try {
      if (checkpointed_step != sim->step_count()) io::write_checkpoint(dir, *sim);
      failure += "; a checkpoint was written, continue with: grainflow resume " + dir;
    } catch (const std::exception& e) {
      failure += "; could not write a checkpoint: " + std::string(e.what());
    }
  } else if (exit_code == exit_runtime) {
    // The failing state, for inspection, kept apart so that resume starts from the last good one.
    const std::string failed_dir = dir + "/failed";
    try {
      std::error_code ec;
      fs::create_directories(failed_dir, ec);
      io::write_checkpoint(failed_dir, *sim);
      failure += "; last state in " + io::list_checkpoints(failed_dir).front();
    } catch (const std::exception& e) {
      failure += "; could not write the last state: " + std::string(e.what());
    }
  }
  if (exit_code != exit_ok) timing.status = exit_code == exit_runtime ? "failed: " + failure : "interrupted";
  if (cfg.output.final_state) io::write_final_state(dir + "/final_state.csv", *sim);
  if (cfg.observe.convection_nx > 0) io::write_convection(dir, *sim);
  io::write_summary(dir + "/summary.json", *sim, timing);
  if (exit_code == exit_runtime) throw RuntimeGuardError(failure);
  if (exit_code == exit_interrupted) throw Error(exit_interrupted, failure);
  if (!quiet)
    std::cerr << "grainflow: done, state_hash " << io::hex64(sim->state_hash()) << ", summary in " << dir
              << "/summary.json\n";
  return exit_ok;
}

}  // namespace grainflow
