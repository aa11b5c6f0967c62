// The Python module `grainflow` (pybind11): configurations with the file's validation, a
// steerable 2D simulation whose state arrays are NumPy views of the engine's memory (no copy),
// stepping with the GIL released, callbacks between steps, checkpoints.
//
//   import grainflow
//   cfg = grainflow.Config.from_toml("samples/brazil_nut.toml")
//   cfg.set("simulation.steps", 2000)
//   sim = grainflow.Simulation(cfg)
//   sim.run(2000, every=500, callback=lambda s: print(s.step_count, s.observe()["kinetic"]))
//   print(sim.state_hash())
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "engine/app/run.hpp"
#include "engine/core/errors.hpp"
#include "engine/io/checkpoint.hpp"
#include "engine/io/config.hpp"
#include "engine/io/frame_output.hpp"
#include "engine/io/setup.hpp"
#include "engine/io/text_output.hpp"
#include "engine/sim/simulation.hpp"

namespace py = pybind11;
using namespace grainflow;

namespace {

// A configuration as Python holds it: the TOML text it came from, its source name and the
// overrides applied since; every change re-validates the whole, as the command line does.
class GfConfig {
 public:
  GfConfig(std::string text, std::string source, std::vector<std::string> overrides = {})
      : text_(std::move(text)), source_(std::move(source)), overrides_(std::move(overrides)) {
    config_ = parse_config(text_, source_, overrides_);
    resolve_file();
  }
  static GfConfig from_toml(const std::string& path, const std::vector<std::string>& overrides) {
    const Config c = load_config(path, overrides);  // the file's checks (regular file, size, ...)
    GfConfig p(c.toml_text, path);
    p.config_ = c;
    return p;
  }
  static GfConfig from_dict(const py::dict& d) {
    std::ostringstream toml;
    for (const auto& [section, table] : d) {
      toml << "[" << py::str(section).cast<std::string>() << "]\n";
      for (const auto& [key, value] : table.cast<py::dict>())
        toml << py::str(key).cast<std::string>() << " = " << toml_value(py::reinterpret_borrow<py::object>(value))
             << "\n";
    }
    return GfConfig(toml.str(), "(dict)");
  }
  void set(const std::string& key, const py::object& value) {
    std::vector<std::string> next = overrides_;
    next.push_back(key + "=" + toml_value(value));
    Config c = parse_config(text_, source_, next);  // throws ConfigError; nothing changes then
    overrides_ = std::move(next);
    config_ = std::move(c);
    resolve_file();
  }
  std::string to_toml() const { return config_to_toml(config_); }
  const Config& config() const { return config_; }

  // A Python value as a TOML value (numbers, booleans, strings, lists of numbers).
  static std::string toml_value(const py::object& v) {
    if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
    if (py::isinstance<py::int_>(v)) return py::str(v).cast<std::string>();
    if (py::isinstance<py::float_>(v)) {
      std::string s = py::repr(v).cast<std::string>();
      if (s == "nan" || s == "inf" || s == "-inf") return s;
      if (s.find_first_of(".eE") == std::string::npos) s += ".0";
      return s;
    }
    if (py::isinstance<py::str>(v)) {
      std::string out = "\"";
      for (char ch : v.cast<std::string>()) {
        if (ch == '"' || ch == '\\') out += '\\';
        out += ch;
      }
      return out + "\"";
    }
    if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
      std::string out = "[";
      bool first = true;
      for (const auto& e : v) {
        out += (first ? "" : ", ") + toml_value(py::reinterpret_borrow<py::object>(e));
        first = false;
      }
      return out + "]";
    }
    throw InputError("cannot use a " + py::str(v.get_type()).cast<std::string>() + " as a configuration value");
  }

 private:
  void resolve_file() {
    namespace fs = std::filesystem;
    auto& f = config_.particles.file;
    if (!f.empty() && fs::path(f).is_relative() && source_.find('/') != std::string::npos)
      f = (fs::path(source_).parent_path() / f).lexically_normal().string();
  }
  std::string text_, source_;
  std::vector<std::string> overrides_;
  Config config_;
};

// The 2D simulation as Python holds it. The arrays are views into the engine's vectors, which
// never reallocate after set-up (particles are not added or removed), so a view stays valid as
// long as its base, this object, lives: each view keeps it alive.
class GfSimulation {
 public:
  explicit GfSimulation(const GfConfig& cfg) {
    Particles<2> p = make_particles(cfg.config());
    validate_particles(p, cfg.config());
    sim_ = std::make_unique<Simulation>(cfg.config(), std::move(p));
    sim_->keep_contact_forces();  // contacts() reads them
  }
  GfSimulation(const GfConfig& cfg, const py::array_t<double, py::array::c_style | py::array::forcecast>& positions,
               const py::array_t<double, py::array::c_style | py::array::forcecast>& radii,
               const std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>>& velocities) {
    if (positions.ndim() != 2 || positions.shape(1) != 2)
      throw InputError("positions must have shape (n, 2), not " + shape_of(positions));
    const auto n = positions.shape(0);
    if (radii.ndim() != 1 || radii.shape(0) != n)
      throw InputError("radii must have shape (" + std::to_string(n) + ",), not " + shape_of(radii));
    if (velocities && (velocities->ndim() != 2 || velocities->shape(0) != n || velocities->shape(1) != 2))
      throw InputError("velocities must have shape (" + std::to_string(n) + ", 2), not " + shape_of(*velocities));
    Particles<2> p;
    auto x = positions.unchecked<2>();
    auto r = radii.unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) {
      if (!(r(i) > 0)) throw InputError("radii[" + std::to_string(i) + "] = " + std::to_string(r(i)) + ": must be > 0");
      Vec<2> v = Vec<2>::Zero();
      if (velocities) v = Vec<2>(velocities->at(i, 0), velocities->at(i, 1));
      p.add(Vec<2>(x(i, 0), x(i, 1)), v, 0.0, r(i), cfg.config().particles.density, ParticleType::grain);
    }
    validate_particles(p, cfg.config());
    sim_ = std::make_unique<Simulation>(cfg.config(), std::move(p));
    sim_->keep_contact_forces();  // contacts() reads them
  }
  explicit GfSimulation(std::unique_ptr<Simulation> s) : sim_(std::move(s)) { sim_->keep_contact_forces(); }

  static GfSimulation resume(const std::string& dir) { return GfSimulation(io::load_newest_checkpoint(dir, {})); }
  void checkpoint(const std::string& dir) {
    std::filesystem::create_directories(dir);
    io::write_checkpoint(dir, *sim_, "");
  }

  void step() { advance(1); }
  // Runs steps (in chunks of `every` with the callback between them); the GIL is released
  // while stepping, so a TBB run uses its threads and other Python threads may run.
  void run(long steps, long every, const std::function<void(py::object)>& callback, py::object self) {
    if (steps < 0) throw InputError("steps = " + std::to_string(steps) + ": must be >= 0");
    if (every < 0) throw InputError("every = " + std::to_string(every) + ": must be >= 0");
    long done = 0;
    while (done < steps) {
      const long chunk = every > 0 ? std::min(every, steps - done) : steps - done;
      advance(chunk);
      done += chunk;
      if (callback && every > 0) callback(self);
    }
  }
  std::string state_hash() const {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(sim_->state_hash()));
    return buf;
  }
  py::dict observe() const {
    const Observables o = sim_->observe();
    py::dict d;
    d["step"] = o.step;
    d["time"] = o.time;
    d["kinetic"] = o.kinetic;
    d["potential"] = o.potential;
    d["elastic"] = o.elastic;
    d["contacts"] = o.contacts;
    d["wall_contacts"] = o.wall_contacts;
    d["sliding"] = o.sliding;
    d["floor_y"] = o.floor_y;
    if (o.has_intruder) d["intruder_height"] = o.intruder_height;
    return d;
  }
  // Contacts of the current step as arrays (copies: they are computed, not stored).
  py::dict contacts() const {
    const io::Frame f = io::make_frame(*sim_);
    const auto m = static_cast<py::ssize_t>(f.contacts.i.size());
    py::array_t<std::int32_t> pairs({m, py::ssize_t{2}});
    auto pv = pairs.mutable_unchecked<2>();
    for (py::ssize_t k = 0; k < m; ++k)
      pv(k, 0) = f.contacts.i[static_cast<std::size_t>(k)], pv(k, 1) = f.contacts.j[static_cast<std::size_t>(k)];
    py::dict d;
    d["pairs"] = pairs;
    d["normal_force"] = py::array_t<double>(m, f.contacts.normal_force.data());
    d["tangential_force"] = py::array_t<double>(m, f.contacts.tangential_force.data());
    d["overlap"] = py::array_t<double>(m, f.contacts.overlap.data());
    return d;
  }

  Simulation& sim() { return *sim_; }

 private:
  static std::string shape_of(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
    return s + (a.ndim() == 1 ? ",)" : ")");
  }
  void advance(long steps) {
    if (failed_) throw std::runtime_error("this simulation stopped at a run-time guard: " + failure_);
    std::string guard;
    int code = exit_ok;
    {
      py::gil_scoped_release release;
      for (long s = 0; s < steps; ++s) {
        // Fused with the next predict unless Python or an output reads the state after it.
        const long next = sim_->step_count() + 1;
        sim_->step(s + 1 < steps && !(session_ && session_->reads_state_after(next)));
        if (session_) {
          code = session_->after_step();  // guards, trace, frames, checkpoints, as the CLI
          if (code != exit_ok) {
            guard = session_->failure();
            break;
          }
        } else {
          guard = sim_->check_guards();
          if (!guard.empty()) break;
        }
      }
    }
    if (!guard.empty()) {
      failed_ = true;
      failure_ = guard;
      if (session_) {
        auto session = std::move(session_);
        py::gil_scoped_release release;
        session->finish(code == exit_ok ? exit_runtime : code);  // throws, with the failure state written
      }
      throw RuntimeGuardError(guard);
    }
  }

 public:
  // Outputs as the CLI writes them, into dir, from the current state on (see RunSession).
  void open_output(const std::string& dir, bool overwrite, bool quiet) {
    if (session_)
      throw InputError("this simulation already writes its outputs to " + out_dir_ + " (close_output() first)");
    RunRequest req;
    req.config = sim_->config();
    req.out_dir = dir;
    req.overwrite = overwrite;
    req.quiet = quiet;
    session_ = std::make_unique<RunSession>(req, *sim_);
    out_dir_ = dir;
  }
  // Writes final_state.csv and summary.json (and the end checkpoint, the last frame); returns
  // the summary's path, or None when no output was open.
  py::object close_output() {
    if (!session_) return py::none();
    auto session = std::move(session_);
    {
      py::gil_scoped_release release;
      session->finish(exit_ok);
    }
    return py::str(out_dir_ + "/summary.json");
  }

 private:
  std::unique_ptr<Simulation> sim_;
  std::unique_ptr<RunSession> session_;  // after sim_: destroyed before it
  std::string out_dir_;
  bool failed_ = false;
  std::string failure_;
};

// A (n, k) or (n,) view of a std::vector<T> owned by the simulation, kept alive by `owner`.
template <class T>
py::array view(std::vector<T>& v, std::size_t components, py::handle owner, bool writable) {
  using Scalar = double;
  const auto n = static_cast<py::ssize_t>(v.size());
  py::array a;
  if (components == 1)
    a = py::array_t<Scalar>({n}, {static_cast<py::ssize_t>(sizeof(Scalar))}, reinterpret_cast<Scalar*>(v.data()),
                            owner);
  else
    a = py::array_t<Scalar>(
        {n, static_cast<py::ssize_t>(components)},
        {static_cast<py::ssize_t>(components * sizeof(Scalar)), static_cast<py::ssize_t>(sizeof(Scalar))},
        reinterpret_cast<Scalar*>(v.data()), owner);
  if (!writable) py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// A run's CSV output (trace.csv, strobe.csv, final_state.csv, ...) as {column: float64 array}:
// '#' lines skipped, a torn last row (a killed run) dropped.
py::dict read_columns(const std::string& path_in) {
  namespace fs = std::filesystem;
  std::string path = path_in;
  if (fs::is_directory(path)) path = (fs::path(path) / "trace.csv").string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open");
  std::string line;
  std::vector<std::string> names;
  std::vector<std::vector<double>> cols;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (names.empty()) {
      names = cells;
      cols.resize(names.size());
      continue;
    }
    if (cells.size() != names.size()) break;  // a torn last row
    std::vector<double> row(cells.size());
    bool ok = true;
    for (std::size_t k = 0; k < cells.size() && ok; ++k) {
      char* end = nullptr;
      row[k] = std::strtod(cells[k].c_str(), &end);
      ok = end != cells[k].c_str();
    }
    if (!ok || in.eof()) break;  // no newline after it: torn
    for (std::size_t k = 0; k < row.size(); ++k) cols[k].push_back(row[k]);
  }
  if (names.empty()) throw IoError(path + ": no header");
  py::dict d;
  for (std::size_t k = 0; k < names.size(); ++k)
    d[py::str(names[k])] = py::array_t<double>(static_cast<py::ssize_t>(cols[k].size()), cols[k].data());
  return d;
}

}  // namespace

PYBIND11_MODULE(grainflow, m) {
  m.doc() = "grainflow: parallel DEM of granular materials (2D disks) from Python";
  m.attr("__version__") = version();
  static py::exception<InputError> config_error(m, "ConfigError", PyExc_ValueError);
  static py::exception<Error> grainflow_error(m, "Error", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      config_error(e.what());
    } catch (const Error& e) {
      grainflow_error(e.what());
    }
  });

  m.def("read_trace", &read_columns, py::arg("path"),
        "A run's trace.csv (give the run directory or a CSV path: strobe.csv, final_state.csv, ...) as a dict "
        "of NumPy arrays, one per column");
  m.def(
      "read_summary",
      [](const std::string& dir) {
        namespace fs = std::filesystem;
        const std::string path = fs::is_directory(dir) ? (fs::path(dir) / "summary.json").string() : dir;
        std::ifstream in(path);
        if (!in) throw IoError(path + ": cannot open");
        std::stringstream ss;
        ss << in.rdbuf();
        return py::module_::import("json").attr("loads")(ss.str());
      },
      py::arg("dir"), "A run's summary.json as a dict");
  m.def(
      "run",
      [](const GfConfig& cfg, const std::string& out, bool overwrite, bool quiet) {
        RunRequest req;
        req.config = cfg.config();
        req.out_dir = out;
        req.overwrite = overwrite;
        req.quiet = quiet;
        py::gil_scoped_release release;
        return grainflow::run(req);
      },
      py::arg("config"), py::arg("out"), py::arg("overwrite") = false, py::arg("quiet") = true,
      "Run a configuration into a run directory exactly as `grainflow run` does (summary.json, trace.csv, "
      "config.toml, VTK frames, checkpoints); returns the exit code, raises on errors");
  m.def(
      "resume",
      [](const std::string& dir, long steps, bool quiet) {
        RunRequest req;
        req.resume = true;
        req.out_dir = dir;
        req.extra_steps = steps;
        req.quiet = quiet;
        py::gil_scoped_release release;
        return grainflow::run(req);
      },
      py::arg("dir"), py::arg("steps") = -1, py::arg("quiet") = true,
      "Continue a run directory exactly as `grainflow resume DIR [--steps N]` does");

  py::class_<GfConfig>(m, "Config", "A validated configuration (the keys of the TOML file; see README)")
      .def_static("from_toml", &GfConfig::from_toml, py::arg("path"), py::arg("overrides") = std::vector<std::string>{},
                  "Read a TOML file (overrides: 'section.key=value' strings, as --set)")
      .def_static("from_dict", &GfConfig::from_dict, py::arg("sections"),
                  "From {section: {key: value}}, validated like a file")
      .def("set", &GfConfig::set, py::arg("key"), py::arg("value"), "Set 'section.key' (validated; raises ConfigError)")
      .def("to_toml", &GfConfig::to_toml, "The effective configuration, every default filled in")
      .def("__repr__", [](const GfConfig& c) { return "<grainflow.Config " + c.config().source + ">"; });

  py::class_<GfSimulation>(m, "Simulation", "A 2D simulation: state arrays are NumPy views of the engine's memory")
      .def(py::init<const GfConfig&>(), py::arg("config"))
      .def(py::init<const GfConfig&, const py::array_t<double, py::array::c_style | py::array::forcecast>&,
                    const py::array_t<double, py::array::c_style | py::array::forcecast>&,
                    const std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>>&>(),
           py::arg("config"), py::arg("positions"), py::arg("radii"), py::arg("velocities") = py::none())
      .def_static("resume", &GfSimulation::resume, py::arg("dir"), "The newest valid checkpoint of a run directory")
      .def("checkpoint", &GfSimulation::checkpoint, py::arg("dir"), "Write a checkpoint into dir")
      .def("open_output", &GfSimulation::open_output, py::arg("dir"), py::arg("overwrite") = false,
           py::arg("quiet") = true,
           "Write the CLI's outputs into dir from now on: config.toml, trace.csv (this state is its first row), "
           "strobe.csv, VTK frames and checkpoints at the configured cadences; close_output() writes "
           "final_state.csv and summary.json. Refuses a directory holding another run unless overwrite")
      .def("close_output", &GfSimulation::close_output, "Finish the outputs; returns the summary.json path")
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__",
           [](GfSimulation& s, py::object type, py::object, py::object) {
             if (type.is_none()) s.close_output();
             return false;
           })
      .def("step", &GfSimulation::step, "One step (GIL released)")
      .def(
          "run",
          [](py::object self, long steps, long every, const std::function<void(py::object)>& callback) {
            self.cast<GfSimulation&>().run(steps, every, callback, self);
          },
          py::arg("steps"), py::arg("every") = 0, py::arg("callback") = nullptr,
          "Run steps; with every and callback, callback(sim) every `every` steps")
      .def_property_readonly("time", [](GfSimulation& s) { return s.sim().time(); })
      .def_property_readonly("step_count", [](GfSimulation& s) { return s.sim().step_count(); })
      .def_property_readonly("dt", [](GfSimulation& s) { return s.sim().derived().dt; })
      .def("state_hash", &GfSimulation::state_hash, "FNV-1a of the state's bits, as summary.json's state_hash")
      .def("observe", &GfSimulation::observe, "The trace's observables now, as a dict")
      .def("contacts", &GfSimulation::contacts, "pairs (m, 2), normal_force, tangential_force, overlap (copies)")
      // Views (no copy). Writable: positions, velocities, angular_velocities, between steps; a
      // moved grain is picked up by the neighbour check (displacement from the last rebuild).
      .def_property_readonly(
          "positions",
          [](py::object self) { return view(self.cast<GfSimulation&>().sim().particles_mut().x, 2, self, true); })
      .def_property_readonly(
          "velocities",
          [](py::object self) { return view(self.cast<GfSimulation&>().sim().particles_mut().v, 2, self, true); })
      .def_property_readonly(
          "angular_velocities",
          [](py::object self) { return view(self.cast<GfSimulation&>().sim().particles_mut().w, 1, self, true); })
      .def_property_readonly(
          "radii",
          [](py::object self) { return view(self.cast<GfSimulation&>().sim().particles_mut().radius, 1, self, false); })
      .def_property_readonly(
          "forces",
          [](py::object self) { return view(self.cast<GfSimulation&>().sim().particles_mut().f, 2, self, false); })
      .def_property_readonly("ids", [](GfSimulation& s) {
        py::array_t<std::int64_t> ids(static_cast<py::ssize_t>(s.sim().particles().size()));
        auto v = ids.mutable_unchecked<1>();
        for (py::ssize_t i = 0; i < ids.shape(0); ++i) v(i) = i;
        return ids;
      });
}
