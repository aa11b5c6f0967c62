// Particle generator (loose lattice or jittered lattice filling the box from the bottom, an
// optional intruder at the bottom centre), the CSV reader, and the start-up checks.
#include "engine/io/setup.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <span>
#include <sstream>
#include <string_view>

#include "algorithms/detection/detection.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/stop.hpp"
#include "engine/io/deposit.hpp"

namespace grainflow {
namespace {

// Portable uniform in [0,1) from a 64-bit engine (std distributions are not portable).
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::string fmt(double v) {  // shortest round-trip text, as in config messages
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// layout = "poured": the intruder rests at the bottom centre, then every grain is dropped at a
// random abscissa and comes to rest by steepest descent (engine/io/deposit.hpp). The seed draws
// each grain's radius and abscissa, so it changes the pour.
Particles<2> pour_particles(const Config& cfg) {
  const auto& pc = cfg.particles;
  std::mt19937_64 rng(pc.seed);
  const double r_max = pc.radius * (1.0 + pc.polydispersity);
  const double width = cfg.box.width;
  if (!(width > 2.0 * r_max))
    throw InputError(cfg.source + ": key 'box.width' = " + fmt(width) + ": narrower than one grain diameter " +
                     fmt(2.0 * r_max));
  Deposit pile(width, r_max);
  double r_intruder = 0.0;
  if (pc.intruder_factor > 0) {
    r_intruder = pc.intruder_factor * r_max;
    if (!(2.0 * r_intruder < width))
      throw InputError(cfg.source + ": key 'particles.intruder_factor' = " + fmt(pc.intruder_factor) +
                       ": the intruder (radius " + fmt(r_intruder) +
                       ") is wider than the box (box.width = " + fmt(width) + ")");
    pile.place_at(0.5 * width, r_intruder);
  }
  Particles<2> p;
  const bool top = cfg.box.walls[1];
  for (long i = 0; i < pc.count; ++i) {
    if ((i & 0xfff) == 0 && stop_requested())
      throw Error(exit_interrupted, "stopped by a signal during set-up (pouring); nothing was written");
    const double r = pc.radius * (1.0 + pc.polydispersity * (2.0 * uniform01(rng) - 1.0));
    const double x = r + (width - 2.0 * r) * uniform01(rng);
    const DepositDisk d = pile.drop(x, r);
    if (top && d.y + d.r > cfg.box.height)
      throw InputError(cfg.source + ": key 'particles.count' = " + std::to_string(pc.count) + ": only " +
                       std::to_string(i) + " grains fit in the box when poured (box.height = " + fmt(cfg.box.height) +
                       ", box.top = true)");
    Vec<2> vel(0, 0);
    if (pc.velocity_spread > 0)
      vel = Vec<2>(pc.velocity_spread * (2 * uniform01(rng) - 1), pc.velocity_spread * (2 * uniform01(rng) - 1));
    p.add(Vec<2>(d.x, d.y), vel, 0.0, r, pc.density, ParticleType::grain);
  }
  if (r_intruder > 0) {
    const DepositDisk& d = pile.disks().front();
    p.add(Vec<2>(d.x, d.y), Vec<2>(0, 0), 0.0, d.r, pc.density, ParticleType::intruder);
  }
  return p;
}

// A row of a particle file without a material column, until assign_materials gives it one.
constexpr std::uint8_t unassigned_material = 0xff;

// The grains' and the intruder's materials (particles.material, particles.intruder_material)
// for the particles that have none yet, and each material's own density.
template <int D>
void assign_materials(Particles<D>& p, const Config& cfg) {
  const MaterialConfig& mc = cfg.material;
  const auto id_of = [&](const std::string& name, const char* key) -> std::uint8_t {
    if (name.empty()) return 0;
    const int m = mc.find(name);
    if (m < 0) {
      throw InputError(cfg.source + ": key 'particles." + key + "' = \"" + name + "\": no such material (" +
                       mc.names() + "; material.name names [material], [materials.NAME] adds one)");
    }
    return static_cast<std::uint8_t>(m);
  };
  const std::uint8_t grain = id_of(cfg.particles.material, "material");
  const std::uint8_t intruder =
      cfg.particles.intruder_material.empty() ? grain : id_of(cfg.particles.intruder_material, "intruder_material");
  for (std::size_t i = 0; i < p.size(); ++i) {
    std::uint8_t& m = p.material[i];
    if (m == unassigned_material) m = p.type[i] == ParticleType::intruder ? intruder : grain;
    if (m > 0) {
      const double rho = mc.extra[static_cast<std::size_t>(m - 1)].density;
      if (rho > 0) p.set_density(i, rho);
    }
  }
}

template <int D>
Particles<D> generate_particles(const Config& cfg);

}  // namespace

template <int D>
Particles<D> make_particles_d(const Config& cfg) {
  Particles<D> p = cfg.particles.file.empty()
                       ? generate_particles<D>(cfg)
                       : read_particle_csv_d<D>(cfg.particles.file, cfg.particles.density, &cfg.material);
  if (cfg.particles.file.empty()) std::fill(p.material.begin(), p.material.end(), unassigned_material);
  assign_materials(p, cfg);
  return p;
}

namespace {

template <int D>
Particles<D> generate_particles(const Config& cfg) {
  using V = Vec<D>;
  const auto& pc = cfg.particles;
  if (pc.layout == "poured") {
    if constexpr (D == 2)
      return pour_particles(cfg);
    else
      throw InputError(cfg.source + ": key 'particles.layout' = \"poured\": the deposition is 2D only; in 3D use " +
                       "\"random\" and let gravity settle the spheres (samples/pour_3d.toml)");
  }
  std::mt19937_64 rng(pc.seed);
  const double r_max = pc.radius * (1.0 + pc.polydispersity);
  const double spacing = 2.0 * r_max * (1.0 + pc.gap);
  const double width = cfg.box.width;
  const bool top = cfg.box.walls[1];
  const double height = cfg.box.height;
  Particles<D> p;
  double r_intruder = 0.0;
  V c_intruder = V::Zero();
  if (pc.intruder_factor > 0) {
    r_intruder = pc.intruder_factor * r_max;
    c_intruder[0] = 0.5 * width;
    c_intruder[1] = r_intruder * (1.0 + pc.gap);
    if constexpr (D == 3) c_intruder[2] = 0.5 * cfg.box.depth;
  }
  // Lattice sites across the box (x, and z in 3D), layer by layer from the floor up.
  auto count_across = [&](const char* key, double extent) {
    const double n = std::floor(extent / spacing);
    if (!(n >= 1))
      throw InputError(cfg.source + ": key '" + key + "' = " + fmt(extent) + ": narrower than one grain spacing " +
                       fmt(spacing));
    if (!(n <= 1e8))  // also keeps the conversion to int defined
      throw InputError(cfg.source + ": key '" + key + "' = " + fmt(extent) + ": more than 1e8 grain spacings " +
                       fmt(spacing) + " wide");
    return static_cast<int>(n);
  };
  const int cols = count_across("box.width", width);
  const int deep = D == 3 ? count_across("box.depth", cfg.box.depth) : 1;
  const double x_margin = 0.5 * (width - cols * spacing);
  const double z_margin = D == 3 ? 0.5 * (cfg.box.depth - deep * spacing) : 0.0;
  const double jitter = pc.layout == "random" ? 0.5 * (spacing - 2.0 * r_max) : 0.0;
  std::vector<V> sites;
  for (long row = 0; static_cast<long>(sites.size()) < pc.count; ++row) {
    if (stop_requested())
      throw Error(exit_interrupted, "stopped by a signal during set-up (particle generation); nothing was written");
    const double y = (static_cast<double>(row) + 0.5) * spacing;
    if (top && y + 0.5 * spacing > height)
      throw InputError(cfg.source + ": key 'particles.count' = " + std::to_string(pc.count) + ": only " +
                       std::to_string(sites.size()) + " grains fit in the box (box.height = " + fmt(height) +
                       ", box.top = true)");
    for (int k = 0; k < deep && static_cast<long>(sites.size()) < pc.count; ++k)
      for (int c = 0; c < cols && static_cast<long>(sites.size()) < pc.count; ++c) {
        V s;
        s[0] = x_margin + (c + 0.5) * spacing;
        s[1] = y;
        if constexpr (D == 3) s[2] = z_margin + (k + 0.5) * spacing;
        if (r_intruder > 0 && (s - c_intruder).norm() < r_intruder + spacing * 0.5 + r_max * pc.gap) continue;
        sites.push_back(s);
      }
    if (row > 100000000) break;
  }
  auto spread = [&](double a) {
    V u;
    // Drawn from the last component to the first: the order in which GCC evaluated the
    // arguments of the 2D code's Vec<2>(draw, draw), kept (now explicit, so portable) so that 2D
    // starts did not change a bit.
    for (int c = D - 1; c >= 0; --c) u[c] = a * (2 * uniform01(rng) - 1);
    return u;
  };
  std::size_t made = 0;
  for (const auto& s : sites) {
    // A long generation listens to the stop signals (SIGINT, SIGTERM, ...) of the run.
    if ((++made & 0xffff) == 0 && stop_requested())
      throw Error(exit_interrupted, "stopped by a signal during set-up (particle generation); nothing was written");
    const double r = pc.radius * (1.0 + pc.polydispersity * (2.0 * uniform01(rng) - 1.0));
    V pos = s;
    if (jitter > 0) pos += spread(jitter);
    V vel = V::Zero();
    if (pc.velocity_spread > 0) vel = spread(pc.velocity_spread);
    p.add(pos, vel, SpinTraits<D>::zero(), r, pc.density, ParticleType::grain);
  }
  if (r_intruder > 0)
    p.add(c_intruder, V::Zero(), SpinTraits<D>::zero(), r_intruder, pc.density, ParticleType::intruder);
  return p;
}

}  // namespace

template <int D>
Particles<D> read_particle_csv_d(const std::string& path, double density, const MaterialConfig* materials) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path + ": cannot open particle file (key 'particles.file'): is a directory");
  // (/dev/zero or a FIFO would be read forever: one endless line in memory.)
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw InputError(path + ": not a regular file (key 'particles.file': a particle file is a CSV text file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open particle file (key 'particles.file')");
  // Read as a stream, line by line: a 10^6-sphere file is 215 MB of text, which the whole-file
  // read held up to four times (the peak of a 10^5-sphere run's memory, massif).
  Particles<D> p = read_particle_stream_d<D>(in, path, density, materials);
  if (in.bad()) throw InputError(path + ": cannot read particle file (key 'particles.file')");
  return p;
}

template <int D>
Particles<D> read_particle_csv_text_d(const std::string& text, const std::string& path, double density,
                                      const MaterialConfig* materials) {
  std::istringstream in(text);
  return read_particle_stream_d<D>(in, path, density, materials);
}

template <int D>
Particles<D> read_particle_stream_d(std::istream& in, const std::string& path, double density,
                                    const MaterialConfig* materials) {
  // What spreadsheets and editors write: a UTF-8 byte order mark, CRLF line ends, '#' comment
  // lines (before the header too), blank lines.
  const std::string_view bom = "\xEF\xBB\xBF";
  std::string line;
  long lineno = 0;
  auto next_line = [&]() {
    while (std::getline(in, line)) {
      ++lineno;
      if (lineno == 1 && line.rfind(bom, 0) == 0) line.erase(0, bom.size());
      if (!line.empty() && line.back() == '\r') line.pop_back();
      const auto first = line.find_first_not_of(" \t");
      if (first == std::string::npos || line[first] == '#') continue;
      return true;
    }
    return false;
  };
  const char* header_hint = D == 2 ? "x,y,radius" : "x,y,z,radius";
  if (!next_line()) throw InputError(path + ":1: empty particle file (expected a header " + header_hint + ")");
  const long header_line = lineno;
  std::map<std::string, int> col;
  std::size_t ncol = 0;
  {
    std::stringstream ss(line);
    std::string name;
    while (std::getline(ss, name, ',')) {
      name.erase(std::remove_if(name.begin(), name.end(),
                                [](char ch) { return std::isspace(static_cast<unsigned char>(ch)); }),
                 name.end());
      if (!col.emplace(name, static_cast<int>(ncol)).second)
        throw InputError(path + ":" + std::to_string(header_line) + ": column '" + name +
                         "' appears twice in the header");
      ++ncol;
    }
  }
  for (const char* need : {"x", "y", "z", "radius"}) {
    if (D == 2 && need[0] == 'z') continue;
    if (!col.count(need))
      throw InputError(path + ":" + std::to_string(header_line) + ": header lacks column '" + std::string(need) + "'" +
                       (D == 3 && need[0] == 'z' ? " (simulation.dimension = 3: spheres need x,y,z,radius)" : ""));
  }
  // Columns of the other dimension are an error, not ignored: a 3D file read as 2D would
  // silently lose its z.
  static constexpr const char* other_2d[] = {"z", "vz", "wx", "wy", "wz"};
  static constexpr const char* other_3d[] = {"omega"};
  const auto others = D == 2 ? std::span<const char* const>(other_2d) : std::span<const char* const>(other_3d);
  for (const char* other : others)
    if (col.count(other))
      throw InputError(path + ":" + std::to_string(header_line) + ": column '" + other + "' in a " +
                       (D == 2 ? "2D particle file (columns x,y,radius[,vx,vy,omega]; a 3D file needs "
                                 "simulation.dimension = 3)"
                               : "3D particle file (the spin of a sphere is wx,wy,wz)"));
  Particles<D> p;
  while (next_line()) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (cells.size() != ncol)
      throw InputError(path + ":" + std::to_string(lineno) + ": expected " + std::to_string(ncol) + " columns, found " +
                       std::to_string(cells.size()) + " (truncated row?)");
    auto get = [&](const char* name, double def) {
      auto it = col.find(name);
      if (it == col.end()) return def;
      const std::string& s = cells[static_cast<std::size_t>(it->second)];
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(s.c_str(), &end);
      while (end && *end && std::isspace(static_cast<unsigned char>(*end))) ++end;
      if (s.empty() || end == s.c_str() || end != s.c_str() + s.size() || errno == ERANGE || !std::isfinite(v))
        throw InputError(path + ":" + std::to_string(lineno) + ": column '" + name + "' has bad value '" + s + "'");
      return v;
    };
    const double r = get("radius", 0);
    if (!(r > 0))
      throw InputError(path + ":" + std::to_string(lineno) + ": column 'radius' has bad value '" +
                       cells[static_cast<std::size_t>(col.at("radius"))] + "' (must be > 0)");
    // The material column names a material of the configuration; without it the rows get
    // particles.material (assign_materials).
    std::uint8_t mat = materials ? unassigned_material : 0;
    if (const auto it = col.find("material"); it != col.end()) {
      std::string name = cells[static_cast<std::size_t>(it->second)];
      name.erase(std::remove_if(name.begin(), name.end(),
                                [](char ch) { return std::isspace(static_cast<unsigned char>(ch)); }),
                 name.end());
      const int m = materials ? materials->find(name) : (name == "grain" ? 0 : -1);
      if (m < 0) {
        throw InputError(path + ":" + std::to_string(lineno) + ": column 'material' has bad value '" + name +
                         "' (the configuration's materials: " + (materials ? materials->names() : "grain") + ")");
      }
      mat = static_cast<std::uint8_t>(m);
    }
    const double rho = mat > 0 && mat != unassigned_material && materials->extra[mat - 1u].density > 0
                           ? materials->extra[mat - 1u].density
                           : density;
    if constexpr (D == 2)
      p.add(Vec<2>(get("x", 0), get("y", 0)), Vec<2>(get("vx", 0), get("vy", 0)), get("omega", 0), r, rho,
            ParticleType::grain, mat);
    else
      p.add(Vec<3>(get("x", 0), get("y", 0), get("z", 0)), Vec<3>(get("vx", 0), get("vy", 0), get("vz", 0)),
            Eigen::Vector3d(get("wx", 0), get("wy", 0), get("wz", 0)), r, rho, ParticleType::grain, mat);
  }
  if (p.size() == 0) throw InputError(path + ": no particles (only a header)");
  // The largest grain, if it is much larger than the rest, is the intruder.
  double median;
  {
    std::vector<double> r(p.radius);
    std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
    median = r[r.size() / 2];
  }
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.radius[i] > 2.0 * median) p.type[i] = ParticleType::intruder;
  return p;
}

template <int D>
void validate_particles(const Particles<D>& p, const Config& cfg) {
  const auto& b = cfg.box;
  const std::string where = cfg.particles.file.empty() ? cfg.source : cfg.particles.file;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double x = p.x[i].x(), y = p.x[i].y(), r = p.radius[i];
    if (!(p.mass[i] > 0 && std::isfinite(p.mass[i]) && std::isfinite(p.inv_mass[i]) &&
          std::isfinite(p.inv_inertia[i]) && p.inertia[i] > 0 && std::isfinite(p.inertia[i]))) {
      std::ostringstream os;
      os << where << ": particle " << i << " radius " << r << " with particles.density = " << cfg.particles.density
         << " gives mass " << p.mass[i] << ", not a positive finite number";
      throw InputError(os.str());
    }
    const double tol = cfg.particles.max_start_overlap * r;
    bool out = (b.walls[0] && y - r < -tol) || (b.walls[1] && y + r > b.height + tol) || (b.walls[2] && x - r < -tol) ||
               (b.walls[3] && x + r > b.width + tol);
    if constexpr (D == 3) {
      const double z = p.x[i].z();
      out = out || (b.walls[4] && z - r < -tol) || (b.walls[5] && z + r > b.depth + tol);
    }
    if (out) {
      std::ostringstream os;
      os << where << ": particle " << i << " at (" << x << ", " << y;
      if constexpr (D == 3) os << ", " << p.x[i].z();
      os << ") radius " << r << " is outside the box (box.width = " << b.width << ", box.height = " << b.height;
      if constexpr (D == 3) os << ", box.depth = " << b.depth;
      os << ")";
      throw InputError(os.str());
    }
  }
  // Overlaps at start, with the same cell search the run uses.
  Config c = cfg;
  c.parallel.backend = BackendKind::serial;
  auto exec = make_executor(c.parallel.executor());
  CellGrid<D> grid(p);
  PairListT<D> list;
  grid.build_pairs(p, 0.0, CellInsertion::counting, *exec, 1024, list);
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::uint32_t k = list.row[i]; k < list.row[i + 1]; ++k) {
      const std::uint32_t j = list.partner[k];
      const double ov = p.radius[i] + p.radius[j] - (p.x[i] - p.x[j]).norm();
      if (ov > cfg.particles.max_start_overlap * std::min(p.radius[i], p.radius[j])) {
        std::ostringstream os;
        os << where << ": particles " << i << " and " << j << " overlap by " << ov
           << " at start (more than particles.max_start_overlap = " << cfg.particles.max_start_overlap
           << " of a radius)";
        throw InputError(os.str());
      }
    }
}

template Particles<2> make_particles_d<2>(const Config&);
template Particles<3> make_particles_d<3>(const Config&);
template Particles<2> read_particle_csv_d<2>(const std::string&, double, const MaterialConfig*);
template Particles<3> read_particle_csv_d<3>(const std::string&, double, const MaterialConfig*);
template Particles<2> read_particle_stream_d<2>(std::istream&, const std::string&, double, const MaterialConfig*);
template Particles<3> read_particle_stream_d<3>(std::istream&, const std::string&, double, const MaterialConfig*);
template Particles<2> read_particle_csv_text_d<2>(const std::string&, const std::string&, double,
                                                  const MaterialConfig*);
template Particles<3> read_particle_csv_text_d<3>(const std::string&, const std::string&, double,
                                                  const MaterialConfig*);
template void validate_particles(const Particles<2>&, const Config&);
template void validate_particles(const Particles<3>&, const Config&);

}  // namespace grainflow
