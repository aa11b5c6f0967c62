// trace.csv, final_state.csv and summary.json.
#include "engine/io/text_output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/version.hpp"

namespace grainflow::io {
namespace {

const char* trace_header =
    "step,time,cycle,phase,kinetic_energy,potential_energy,elastic_energy,contacts,wall_contacts,sliding,floor_y,"
    "intruder_x,intruder_y,intruder_height,wall_work,dissipated_normal,dissipated_tangential,dissipated_sliding\n";

// A failed run can hold NaN / inf observables, which JSON has no numbers for: write null.
std::string json_non_finite_as_null(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t k = 0; k < text.size();) {
    if (k >= 2 && text[k - 2] == ':' && text[k - 1] == ' ') {
      std::size_t e = k + (text[k] == '-' ? 1 : 0);
      const std::size_t b = e;
      while (e < text.size() && std::isalpha(static_cast<unsigned char>(text[e]))) ++e;
      const std::string word = text.substr(b, e - b);
      if ((word == "nan" || word == "inf") && e < text.size() &&
          (text[e] == ',' || text[e] == '}' || text[e] == '\n')) {
        out += "null";
        k = e;
        continue;
      }
    }
    out += text[k++];
  }
  return out;
}

}  // namespace

std::string hex64(unsigned long long v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", v);
  return buf;
}

TraceWriter::TraceWriter(const std::string& path, bool append, long after_step, const std::string& run_id)
    : path_(path) {
  std::string keep;
  if (append) {
    // Keep the header and complete rows up to after_step; a partial last line is dropped.
    std::ifstream in(path);
    std::string line;
    bool first = true;
    while (std::getline(in, line)) {
      if (in.eof()) break;                            // no newline: an incomplete row
      if (!line.empty() && line[0] == '#') continue;  // the run id line
      if (first) {
        first = false;
        continue;
      }
      const long step = std::strtol(line.c_str(), nullptr, 10);
      if (step <= after_step) keep += line + "\n";
    }
  }
  const std::string text =
      (run_id.empty() ? std::string() : "# grainflow run_id " + run_id + "\n") + std::string(trace_header) + keep;
  write_file_atomically(path, text);
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND);
  if (fd_ < 0) throw IoError("cannot write " + path + ": " + std::strerror(errno));
}

TraceWriter::~TraceWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void TraceWriter::write(const Observables& o) {
  char buf[1024];
  const int n =
      std::snprintf(buf, sizeof buf,
                    "%ld,%.10g,%ld,%.6f,%.10g,%.10g,%.10g,%zu,%zu,%zu,%.10g,%.10g,%.10g,%.6f,%.10g,%.10g,%.10g,%.10g\n",
                    o.step, o.time, o.cycle, o.phase, o.kinetic, o.potential, o.elastic, o.contacts, o.wall_contacts,
                    o.sliding, o.floor_y, o.has_intruder ? o.intruder_x : 0.0, o.has_intruder ? o.intruder_y : 0.0,
                    o.has_intruder ? o.intruder_height : 0.0, o.energy.wall_work, o.energy.normal_damping,
                    o.energy.tangential_damping, o.energy.sliding);
  write_all(fd_, buf, static_cast<std::size_t>(n), path_);  // one write: a row is complete or absent
}

void TraceWriter::sync() {
  if (fd_ >= 0) ::fsync(fd_);
}

void write_final_state(const std::string& path, const Simulation& sim) {
  const auto& p = sim.particles();
  std::string text = "id,x,y,vx,vy,omega,radius\n";
  text.reserve(p.size() * 130 + 32);
  char buf[256];
  for (std::size_t i = 0; i < p.size(); ++i) {
    const int n = std::snprintf(buf, sizeof buf, "%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", i, p.x[i][0], p.x[i][1],
                                p.v[i][0], p.v[i][1], p.w[i], p.radius[i]);
    text.append(buf, static_cast<std::size_t>(n));
  }
  write_file_atomically(path, text);
}

void write_summary(const std::string& path, Simulation& sim, const RunTiming& timing) {
  const Config& c = sim.config();
  const Derived& d = sim.derived();
  const Observables o = sim.observe();
  const auto n = static_cast<double>(sim.particles().size());
  std::ostringstream os;
  os.precision(17);
  auto str = [](const std::string& s) {
    std::string out = "\"";
    for (char ch : s) {
      if (ch == '"' || ch == '\\') out += '\\';
      if (static_cast<unsigned char>(ch) < 0x20) continue;
      out += ch;
    }
    return out + "\"";
  };
  os << "{\n";
  os << "  \"grainflow_version\": " << str(version()) << ",\n";
  os << "  \"status\": " << str(timing.status) << ",\n";
  if (!timing.run_id.empty()) os << "  \"run_id\": " << str(timing.run_id) << ",\n";
  os << "  \"config\": " << str(c.source) << ",\n";
  os << "  \"particles\": " << sim.particles().size() << ",\n";
  os << "  \"steps\": " << sim.step_count() << ",\n";
  os << "  \"steps_this_run\": " << timing.steps_run << ",\n";
  os << "  \"dt\": " << d.dt << ",\n";
  os << "  \"collision_time\": " << d.collision_time << ",\n";
  os << "  \"simulated_time\": " << sim.time() << ",\n";
  os << "  \"wall_seconds\": " << timing.wall_seconds << ",\n";
  os << "  \"particle_steps_per_second\": "
     << (timing.wall_seconds > 0 ? n * static_cast<double>(timing.steps_run) / timing.wall_seconds : 0.0) << ",\n";
  os << "  \"backend\": " << str(to_string(c.parallel.backend)) << ",\n";
  os << "  \"threads\": " << c.parallel.threads << ",\n";
  os << "  \"schedule\": " << str(c.parallel.schedule) << ",\n";
  os << "  \"chunk\": " << c.parallel.chunk << ",\n";
  os << "  \"partitioner\": " << str(c.parallel.partitioner) << ",\n";
  os << "  \"grain\": " << c.parallel.grain << ",\n";
  os << "  \"force_mode\": " << str(to_string(c.parallel.force_mode)) << ",\n";
  os << "  \"simd\": " << str(sim.kernels_name()) << ",\n";
  os << "  \"cell_insertion\": " << str(to_string(c.neighbours.insertion)) << ",\n";
  os << "  \"detector\": " << str(to_string(c.simulation.detector)) << ",\n";
  os << "  \"integrator\": " << str(to_string(c.simulation.integrator)) << ",\n";
  os << "  \"contact_law\": " << str(sim.law().name()) << ",\n";
  os << "  \"skin\": " << d.skin << ",\n";
  os << "  \"neighbour_rebuilds\": " << sim.rebuilds() << ",\n";
  os << "  \"contacts\": " << o.contacts << ",\n";
  os << "  \"wall_contacts\": " << o.wall_contacts << ",\n";
  os << "  \"kinetic_energy\": " << o.kinetic << ",\n";
  os << "  \"shaking\": {\"amplitude\": " << d.amplitude << ", \"omega\": " << d.omega << ", \"gamma\": " << d.gamma
     << ", \"period\": " << d.period << ", \"g\": " << d.g << "},\n";
  if (o.has_intruder) os << "  \"intruder_height\": " << o.intruder_height << ",\n";
  os << "  \"energy\": {\"wall_work\": " << o.energy.wall_work << ", \"dissipated_normal\": " << o.energy.normal_damping
     << ", \"dissipated_tangential\": " << o.energy.tangential_damping
     << ", \"dissipated_sliding\": " << o.energy.sliding << "},\n";
  const auto& st = sim.stage_seconds();
  os << "  \"stages\": {";
  // The paper's five routines; wall motion is in predict and wall forces in forces.
  os << "\"predict\": " << st[static_cast<std::size_t>(Stage::predict)] + st[static_cast<std::size_t>(Stage::walls)]
     << ", \"neighbours\": " << st[static_cast<std::size_t>(Stage::neighbours)]
     << ", \"detect\": " << st[static_cast<std::size_t>(Stage::detect)] << ", \"forces\": "
     << st[static_cast<std::size_t>(Stage::forces)] + st[static_cast<std::size_t>(Stage::wall_forces)]
     << ", \"correct\": " << st[static_cast<std::size_t>(Stage::correct)] << "},\n";
  os << "  \"stage_detail\": {";
  for (std::size_t s = 0; s < stage_count; ++s) os << (s ? ", " : "") << "\"" << stage_table[s].name << "\": " << st[s];
  os << "},\n";
  os << "  \"state_hash\": " << str(hex64(sim.state_hash())) << "\n";
  os << "}\n";
  write_file_atomically(path, json_non_finite_as_null(os.str()));
}

}  // namespace grainflow::io
