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
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/version.hpp"

namespace grainflow::io {
namespace {

const char* trace_header =
    "step,time,cycle,phase,kinetic_energy,potential_energy,elastic_energy,contacts,wall_contacts,sliding,floor_y,"
    "intruder_x,intruder_y,intruder_height,wall_work,dissipated_normal,dissipated_tangential,dissipated_sliding,"
    "dissipated_rolling,bottom_fx,bottom_fy,bottom_torque,top_fx,top_fy,top_torque,left_fx,left_fy,left_torque,right_"
    "fx,right_fy,"
    "right_torque\n";
constexpr const char* wall_names[] = {"bottom", "top", "left", "right", "back", "front"};

// 3D: intruder_z after intruder_y, and per wall (six) the force and the torque as 3 components.
std::string trace_header_3d() {
  std::string h =
      "step,time,cycle,phase,kinetic_energy,potential_energy,elastic_energy,contacts,wall_contacts,sliding,floor_y,"
      "intruder_x,intruder_y,intruder_z,intruder_height,wall_work,dissipated_normal,dissipated_tangential,"
      "dissipated_sliding,dissipated_rolling";
  for (const char* w : wall_names)
    for (const char* c : {"_fx", "_fy", "_fz", "_tx", "_ty", "_tz"}) h += std::string(",") + w + c;
  return h + "\n";
}

}  // namespace

std::string hex64(unsigned long long v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", v);
  return buf;
}

RowFile::RowFile(const std::string& path, const char* header, bool append, long after_step, const std::string& run_id)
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
      (run_id.empty() ? std::string() : "# grainflow run_id " + run_id + "\n") + std::string(header) + keep;
  write_file_atomically(path, text);
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND);
  if (fd_ < 0) throw IoError("cannot write " + path + ": " + std::strerror(errno));
}

RowFile::~RowFile() {
  if (fd_ >= 0) ::close(fd_);
}

void RowFile::append_row(const char* text, std::size_t len) {
  write_all(fd_, text, len, path_);  // one write: a row is complete or absent
}

void RowFile::sync() {
  if (fd_ >= 0) ::fsync(fd_);
}

TraceWriter::TraceWriter(const std::string& path, bool append, long after_step, const std::string& run_id,
                         int dimension)
    : RowFile(path, dimension == 3 ? trace_header_3d().c_str() : trace_header, append, after_step, run_id),
      dimension_(dimension) {}

StrobeWriter::StrobeWriter(const std::string& path, bool append, long after_step, const std::string& run_id)
    : RowFile(
          path,
          "step,cycle,time,phase,floor_y,intruder_height,surface_height,intruder_depth,contacts,kinetic_energy_box\n",
          append, after_step, run_id) {}

void StrobeWriter::write(const StrobeRow& r) {
  char buf[512];
  const int n = std::snprintf(buf, sizeof buf, "%ld,%ld,%.10g,%.6f,%.10g,%.10g,%.10g,%.10g,%llu,%.10g\n", r.step,
                              r.cycle, r.time, r.phase, r.floor_y, r.intruder_height, r.surface_height,
                              r.intruder_depth, static_cast<unsigned long long>(r.contacts), r.kinetic_energy);
  append_row(buf, static_cast<std::size_t>(n));
}

void TraceWriter::write(const Observables& o) {
  char buf[2048];
  const bool three = dimension_ == 3;
  int n = std::snprintf(buf, sizeof buf, "%ld,%.10g,%ld,%.6f,%.10g,%.10g,%.10g,%zu,%zu,%zu,%.10g,%.10g,%.10g", o.step,
                        o.time, o.cycle, o.phase, o.kinetic, o.potential, o.elastic, o.contacts, o.wall_contacts,
                        o.sliding, o.floor_y, o.has_intruder ? o.intruder_x : 0.0, o.has_intruder ? o.intruder_y : 0.0);
  if (three)
    n +=
        std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), ",%.10g", o.has_intruder ? o.intruder_z : 0.0);
  n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), ",%.6f,%.10g,%.10g,%.10g,%.10g,%.10g",
                     o.has_intruder ? o.intruder_height : 0.0, o.energy.wall_work, o.energy.normal_damping,
                     o.energy.tangential_damping, o.energy.sliding, o.energy.rolling);
  // The wall columns go into the same buffer (no allocation per row): 2D 4 walls x 3 numbers,
  // 3D 6 x 6, both fit in 2 KiB.
  std::size_t len = static_cast<std::size_t>(n);
  for (int w = 0; w < (three ? 6 : 4); ++w) {  // the force each wall receives and its torque about its midpoint
    const auto wu = static_cast<std::size_t>(w);
    const auto& f = o.wall_force[wu];
    const auto& t = o.wall_torque[wu];
    const int m = three ? std::snprintf(buf + len, sizeof buf - len, ",%.10g,%.10g,%.10g,%.10g,%.10g,%.10g", f[0], f[1],
                                        f[2], t[0], t[1], t[2])
                        : std::snprintf(buf + len, sizeof buf - len, ",%.10g,%.10g,%.10g", f[0], f[1], t[2]);
    len += static_cast<std::size_t>(m);
    if (len + 1 >= sizeof buf) throw IoError("trace row too long for " + path_);  // unreachable with %.10g
  }
  buf[len++] = '\n';
  append_row(buf, len);
}

// 2D: id,x,y,vx,vy,omega,radius; 3D: id,x,y,z,vx,vy,vz,wx,wy,wz,radius (full precision); with
// several materials a last column, material (its name), so that particles.file reads it back.
template <int D>
void write_final_state(const std::string& path, const SimulationT<D>& sim) {
  sim.require_current("final_state.csv");
  const auto& p = sim.particles();
  const MaterialConfig& mc = sim.config().material;
  const bool materials = mc.count() > 1;
  std::string text = D == 2 ? "id,x,y,vx,vy,omega,radius" : "id,x,y,z,vx,vy,vz,wx,wy,wz,radius";
  text += materials ? ",material\n" : "\n";
  text.reserve(p.size() * (D == 2 ? 130 : 200) + 32);
  char buf[512];
  for (std::size_t i = 0; i < p.size(); ++i) {
    int n;
    if constexpr (D == 2) {
      n = std::snprintf(buf, sizeof buf, "%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", i, p.x[i][0], p.x[i][1],
                        p.v[i][0], p.v[i][1], p.w[i], p.radius[i]);
    } else {
      n = std::snprintf(buf, sizeof buf, "%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", i,
                        p.x[i][0], p.x[i][1], p.x[i][2], p.v[i][0], p.v[i][1], p.v[i][2], p.w[i][0], p.w[i][1],
                        p.w[i][2], p.radius[i]);
    }
    if (materials) {
      text.append(buf, static_cast<std::size_t>(n) - 1);  // before its '\n'
      text += "," + mc.name_of(p.material[i]) + "\n";
    } else {
      text.append(buf, static_cast<std::size_t>(n));
    }
  }
  write_file_atomically(path, text);
}

// summary.json through nlohmann::json (Debian nlohmann-json3-dev): every string escaped as JSON
// says (a tab in a file name is "\t", not dropped), NaN and infinity of a failed run as null.
template <int D>
void write_summary(const std::string& path, SimulationT<D>& sim, const RunTiming& timing) {
  using json = nlohmann::ordered_json;
  const Config& c = sim.config();
  const Derived& d = sim.derived();
  const Observables o = sim.observe();
  const auto n = static_cast<double>(sim.particles().size());
  json j;
  j["grainflow_version"] = version();
  j["grainflow_commit"] = build_commit();  // git describe of the tree the binary was built from
  j["status"] = timing.status;
  if (!timing.run_id.empty()) j["run_id"] = timing.run_id;
  j["config"] = c.source;
  j["dimension"] = D;
  j["particles"] = sim.particles().size();
  j["law"] = law_info(c.material.law).name;
  {  // each material's grain count (one material: {"grain": n})
    json m = json::object();
    const std::vector<std::size_t> count = c.material.grain_counts(sim.particles().material);
    for (int k = 0; k < c.material.count(); ++k) m[c.material.name_of(k)] = count[static_cast<std::size_t>(k)];
    j["materials"] = m;
  }
  j["steps"] = sim.step_count();
  j["steps_this_run"] = timing.steps_run;
  j["dt"] = d.dt;
  j["collision_time"] = d.collision_time;
  j["simulated_time"] = sim.time();
  j["wall_seconds"] = timing.wall_seconds;
  j["particle_steps_per_second"] =
      timing.wall_seconds > 0 ? n * static_cast<double>(timing.steps_run) / timing.wall_seconds : 0.0;
  j["backend"] = to_string(c.parallel.backend);
  j["threads"] = c.parallel.threads;
  j["schedule"] = c.parallel.schedule;
  j["chunk"] = c.parallel.chunk;
  j["partitioner"] = c.parallel.partitioner;
  j["grain"] = c.parallel.grain;
  j["force_mode"] = to_string(c.parallel.force_mode);
  j["simd"] = sim.kernels_name();
  j["cell_insertion"] = to_string(c.neighbours.insertion);
  j["detector"] = to_string(c.simulation.detector);
  j["integrator"] = to_string(c.simulation.integrator);
  j["contact_law"] = sim.law().name();
  j["skin"] = d.skin;
  j["neighbour_rebuilds"] = sim.rebuilds();
  j["fused_steps"] = sim.fused_steps();  // steps whose corrector pass ran the next predictor (this run)
  j["contacts"] = o.contacts;
  j["wall_contacts"] = o.wall_contacts;
  j["kinetic_energy"] = o.kinetic;
  j["shaking"] = {{"amplitude", d.amplitude}, {"omega", d.omega}, {"gamma", d.gamma}, {"period", d.period}, {"g", d.g}};
  if (o.has_intruder) j["intruder_height"] = o.intruder_height;
  if (const BedStats& b = sim.bed(); b.valid)
    j["settled_bed"] = {{"step", b.step},
                        {"time", b.time},
                        {"packing_fraction", b.packing_fraction},
                        {"coordination", b.coordination},
                        {"contacts", b.contacts},
                        {"surface_height", b.surface_height},
                        {"kinetic_energy", b.kinetic_energy}};
  if (c.observe.strobe_phase >= 0 && d.omega > 0)
    j["strobe"] = {{"phase", c.observe.strobe_phase},
                   {"cycles", sim.strobe_state().started ? sim.strobe_state().next - sim.strobe_state().first : 0}};
  j["energy"] = {{"wall_work", o.energy.wall_work},
                 {"dissipated_normal", o.energy.normal_damping},
                 {"dissipated_tangential", o.energy.tangential_damping},
                 {"dissipated_sliding", o.energy.sliding},
                 {"dissipated_rolling", o.energy.rolling}};
  const auto& st = sim.stage_seconds();
  j["stages"] = json::object();
  for (const auto& [name, seconds] : paper_stages(st)) j["stages"][name] = seconds;
  json detail = json::object();
  for (std::size_t k = 0; k < stage_count; ++k) detail[stage_table[k].name] = st[k];
  j["stage_detail"] = detail;
  json wj = json::object();
  for (int w = 0; w < SimulationT<D>::walls; ++w) {
    if (!sim.box().enabled[static_cast<std::size_t>(w)]) continue;
    const auto& f = o.wall_force[static_cast<std::size_t>(w)];
    const auto& t = o.wall_torque[static_cast<std::size_t>(w)];
    wj[wall_names[w]] = {{"force", std::vector<double>(f.begin(), f.begin() + D)},
                         {"torque", D == 2 ? json(t[2]) : json(std::vector<double>(t.begin(), t.end()))}};
  }
  j["walls"] = wj;  // what each wall receives from the grains, torque about its midpoint
  j["state_hash"] = hex64(sim.state_hash());
  // dump: 4 spaces would change nothing a reader needs; 2 as before. Invalid UTF-8 in a path
  // is replaced (U+FFFD) rather than throwing.
  write_file_atomically(path, j.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
}

template void write_final_state(const std::string&, const SimulationT<2>&);
template void write_final_state(const std::string&, const SimulationT<3>&);
template void write_summary(const std::string&, SimulationT<2>&, const RunTiming&);
template void write_summary(const std::string&, SimulationT<3>&, const RunTiming&);

}  // namespace grainflow::io
