// When a run writes its outputs (VTK frames, checkpoints), which cadences it refuses, the run a
// trace.csv names and the settled bed's line: shared by the serial run (run.cpp) and the
// decomposed one (mpi_run.cpp), so that both write the same outputs at the same steps.
#pragma once

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "engine/core/errors.hpp"
#include "engine/sim/simulation.hpp"

namespace grainflow {

// Output cadences in simulated time compare times with this slack, so that a cadence of k dt
// fires on the step it lands on despite rounding (times are step * dt).
inline constexpr double time_epsilon = 1e-12;

// When to take VTK frames: every N steps, every T of simulated time, or once per shaking
// cycle at a fixed phase (stroboscopic).
class FrameClock {
 public:
  // A clock that last looked at time t0: on resume it advances through the same sequence of
  // sums as an uninterrupted run, so the frames come at the same steps.
  FrameClock(const OutputConfig& o, const Shaking& sh, double t0) : o_(o), sh_(sh), next_time_(o.interval) {
    if (o.interval > 0)
      while (next_time_ <= t0 + time_epsilon) next_time_ += o.interval;
    last_cycles_ = cycles(t0);
  }
  bool enabled() const { return o_.vtk && (o_.every > 0 || o_.interval > 0 || o_.strobe_phase >= 0); }
  bool due(long s, double t) {
    if (!enabled()) return false;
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
  // In cycles of the sine, so strobe_phase means the same as trace.csv's phase column.
  double cycles(double t) const { return sh_.cycles(t); }
  const OutputConfig& o_;
  const Shaking& sh_;
  double next_time_;
  double last_cycles_ = -1.0;
};

// Whether the cadence (not the first/last-state rule) took a frame at this step: a resumed run
// drops a last-state frame at its checkpoint so that its series equals an uninterrupted run's.
inline bool cadence_frame_at(const OutputConfig& o, const Shaking& sh, long step, double dt) {
  if (step == 0) return true;
  FrameClock clock(o, sh, static_cast<double>(step - 1) * dt);
  return clock.due(step, static_cast<double>(step) * dt);
}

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

// The first line of a trace.csv names its run: "# grainflow run_id <16 hex digits>".
inline std::string trace_run_id(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return "";
  const std::string tag = "# grainflow run_id ";
  return line.rfind(tag, 0) == 0 ? line.substr(tag.size()) : "";
}

// Time cadences below the step would fire every step and make the catch-up loops spin: refused.
template <int D>
void check_cadences(const SimulationT<D>& sim) {
  const auto& o = sim.config().output;
  const double dt = sim.derived().dt;
  auto check = [&](const char* key, double v, const char* instead) {
    if (v > 0 && v < dt) {
      std::ostringstream os;
      os << sim.config().source << ": key '" << key << "' = " << v << ": shorter than the time step dt = " << dt << " ("
         << instead << ")";
      throw InputError(os.str());
    }
  };
  check("output.interval", o.interval, "for a frame every step use output.every = 1");
  check("output.checkpoint_interval", o.checkpoint_interval,
        "for a checkpoint every step use output.checkpoint_every = 1");
}

// The settled bed, printed once as the shaking starts.
inline std::string bed_message(const BedStats& b) {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "grainflow: bed at step %ld (t = %.6g), as the shaking starts: packing fraction %.4f (between 2 d "
                "above the floor and 2 d below the surface), coordination %.3f, surface %.2f d, kinetic energy "
                "%.3g",
                b.step, b.time, b.packing_fraction, b.coordination, b.surface_height, b.kinetic_energy);
  return buf;
}

}  // namespace grainflow
