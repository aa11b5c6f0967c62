// What a simulation is asked to do: plain structs, one per TOML section, with the defaults of
// every key. The io layer fills them from a file (engine/io/config.hpp) and writes them back
// (`grainflow config`); the engine only reads them.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "algorithms/detection/detection.hpp"
#include "algorithms/integrators/integrators.hpp"
#include "algorithms/laws/registry.hpp"
#include "engine/core/executor.hpp"
#include "engine/core/math.hpp"

namespace grainflow {

enum class ForceMode { pair_twice, slots };  // paper's action+reaction per particle, or one slot per contact
inline constexpr std::array<std::pair<const char*, ForceMode>, 2> force_mode_names{
    {{"pair-twice", ForceMode::pair_twice}, {"slots", ForceMode::slots}}};
inline const char* to_string(ForceMode f) { return f == ForceMode::pair_twice ? "pair-twice" : "slots"; }
inline constexpr std::array<const char*, 4> simd_names{"auto", "avx512", "avx2", "sse2"};

struct SimulationConfig {
  int dimension = 2;  // 2: disks in the x-y plane; 3: spheres (y is up in both)
  long steps = 1000;
  double dt = 0.0;  // 0: dt_fraction * collision time of the lightest pair
  // dt = dt_fraction * t_c when dt is not given. Default (< 0): the integrator's own
  // (IntegratorInfo::default_dt_fraction: 0.1, the paper's, for velocity Verlet; 0.005 for Gear).
  double dt_fraction = -1.0;
  bool allow_large_dt = false;
  IntegratorKind integrator = IntegratorKind::gear;
  DetectorKind detector = DetectorKind::cells;
  long trace_every = 100;
  bool energy_budget = false;
  double max_overlap = 0.5;  // run-time guard: overlap / smaller radius
  bool quiet = false;
};

struct ParticlesConfig {
  long count = 0;
  double radius = 1.0;             // mean radius
  double polydispersity = 0.0;     // radii uniform in radius * (1 +- polydispersity)
  double density = 1.0 / pi;       // per area: m = rho pi r^2
  std::string layout = "lattice";  // lattice | random (jittered lattice) | poured (deposition)
  double gap = 0.05;               // lattice spacing = 2 r_max (1 + gap)
  std::uint64_t seed = 1;
  double velocity_spread = 0.0;   // initial velocity components uniform in +- this
  std::string file;               // CSV x,y,radius[,vx,vy,omega]; replaces the generator
  double intruder_factor = 0.0;   // intruder radius / largest grain radius; 0 = none
  std::string material;           // the grains' material (a name; empty: material 0)
  std::string intruder_material;  // the intruder's (empty: the grains')
  // Start-up check: overlap / smaller radius allowed. Settled beds overlap: the sample's settled
  // bed presses its bottom row 0.19 r into the floor (measured), so its final_state.csv must load.
  double max_start_overlap = 0.25;
};
inline constexpr std::array<const char*, 3> layout_names{"lattice", "random", "poured"};

// The sub-sections of [walls] for one wall each, in WallId order.
// By WallId; back (z = 0) and front (z = box.depth) exist in 3D only.
inline constexpr std::array<const char*, 6> wall_section_names{"bottom", "top", "left", "right", "back", "front"};

// How a pair of two different materials gets its parameters without a [pairs.A.B] table:
// harmonic (mix_params in algorithms/laws/registry.hpp), or none (every such pair must have one).
enum class MixingRule { harmonic, none };
inline constexpr std::array<const char*, 2> mixing_names{"harmonic", "none"};

// The lever arm of every contact's torque and of its contact point's velocity
// (material.lever_arm): the contact point (the middle of a pair's overlap, the wall for a wall
// contact; a pair's torques then cancel, angular momentum is conserved), or the full radius
// (LAMMPS gran/* and fix wall/gran, LIGGGHTS: each contact leaves a torque delta x F_t).
enum class LeverArm { contact_point, radius };
inline constexpr std::array<const char*, 2> lever_arm_names{"contact_point", "radius"};

// When a moving wall's velocity is taken for the forces at t + dt (shaking.wall_velocity):
// at the time of the grains' velocity (t + dt/2 for velocity Verlet, t + dt for Gear), or at
// the end of the step whatever the integrator (LAMMPS fix wall/gran wiggle).
enum class WallVelocityTime { grains, end_of_step };
inline constexpr std::array<const char*, 2> wall_velocity_names{"grains", "end_of_step"};

// A grain material beyond the first ([materials.NAME]): the law's parameters, defaulting to
// [material]'s, and its density (0: particles.density).
struct Material {
  std::string name;
  ContactParams params;
  double density = 0.0;
};
inline constexpr int max_materials = 16;

struct MaterialConfig {
  LawKind law = LawKind::linear;                         // the contact law of every contact (material.law)
  ContactParams grain;                                   // material 0: [material]
  std::string name = "grain";                            // material 0's name (material.name)
  ContactParams wall;                                    // [walls]: every wall's default (mu = 0: frictionless)
  std::array<std::optional<ContactParams>, 6> walls{};   // a wall's own ([walls.bottom] ...), by WallId
  std::optional<LawKind> walls_law;                      // [walls] law: every wall's (default: material.law)
  std::array<std::optional<LawKind>, 6> wall_law_own{};  // [walls.bottom] law ...
  std::vector<Material> extra;                           // materials 1, 2, ... ([materials.NAME])
  MixingRule mixing = MixingRule::harmonic;
  LeverArm lever_arm = LeverArm::contact_point;
  // [pairs.A.B] by (a, b), a <= b material ids; [pairs.A.walls] and [pairs.A.bottom] ... by
  // (a, wall id): the contact of a material's grains with a wall.
  std::vector<std::pair<std::pair<int, int>, ContactParams>> pairs, wall_pairs;

  int count() const { return 1 + static_cast<int>(extra.size()); }
  const ContactParams& of(int m) const { return m == 0 ? grain : extra[static_cast<std::size_t>(m - 1)].params; }
  const std::string& name_of(int m) const { return m == 0 ? name : extra[static_cast<std::size_t>(m - 1)].name; }
  int find(const std::string& n) const {
    for (int m = 0; m < count(); ++m)
      if (name_of(m) == n) return m;
    return -1;
  }
  // "grain, steel": the names for a message.
  std::string names() const {
    std::string out;
    for (int m = 0; m < count(); ++m) out += (m ? ", " : "") + name_of(m);
    return out;
  }
  // The number of grains of each material, by id.
  std::vector<std::size_t> grain_counts(const std::vector<std::uint8_t>& material) const {
    std::vector<std::size_t> n(static_cast<std::size_t>(count()), 0);
    for (std::uint8_t m : material) ++n[m];
    return n;
  }
  // The explicit table of a pair, or null.
  const ContactParams* pair_table(int a, int b) const {
    if (a > b) std::swap(a, b);
    for (const auto& [key, p] : pairs)
      if (key == std::pair{a, b}) return &p;
    return nullptr;
  }
  // The parameters of a contact between materials a and b: the explicit table, the material
  // itself when a = b, or the mixing rule (MixingRule::none: validated away by the config).
  ContactParams pair(int a, int b) const {
    if (const ContactParams* t = pair_table(a, b)) return *t;
    if (a == b) return of(a);
    return mix_params(law, of(a), of(b));
  }
  // The law of wall w's contacts (w = -1: [walls]'s).
  LawKind wall_law(int w) const {
    if (w >= 0 && wall_law_own[static_cast<std::size_t>(w)]) return *wall_law_own[static_cast<std::size_t>(w)];
    return walls_law ? *walls_law : law;
  }
  // The parameters of wall w's contacts with material 0's grains.
  const ContactParams& wall_params(std::size_t w) const { return walls[w] ? *walls[w] : wall; }
  // ... and with material m's: [pairs.M.<wall>], else [pairs.M.walls] (wall id -1), else the wall's.
  const ContactParams& wall_params(std::size_t w, int m) const {
    const ContactParams* all = nullptr;
    for (const auto& [key, p] : wall_pairs) {
      if (key.first != m) continue;
      if (key.second == static_cast<int>(w)) return p;
      if (key.second < 0 && wall_law(static_cast<int>(w)) == wall_law(-1)) all = &p;  // same law's keys
    }
    return all ? *all : wall_params(w);
  }
};

struct BoxConfig {
  double width = 80.0, height = 200.0;
  double depth = 0.0;  // 3D: the extent along z (required); 2D: unused
  // By WallId: bottom, top, left, right, and in 3D back, front.
  std::array<bool, 6> walls{true, false, true, true, true, true};
};

struct ShakingConfig {
  double gamma = 0.0;       // A omega^2 / g; used when amplitude is not given
  double amplitude = -1.0;  // < 0: derive from gamma
  double period = 0.0;      // time units; 0: use period_steps
  long period_steps = 0;    // period in time steps (the paper's "2500 a.u.")
  double start_time = 0.0;
  long start_steps = 0;      // shaking starts after this many steps (settling)
  double start_phase = 0.0;  // y = A [sin(w tau + 2 pi phi) - sin(2 pi phi)]; 0.75 starts at rest
  WallVelocityTime wall_velocity = WallVelocityTime::grains;
};

struct NeighbourConfig {
  double skin = -1.0;          // < 0: skin_fraction * mean radius
  double skin_fraction = 0.3;  // of the mean radius, when skin is not given
  long rebuild_every = 0;      // 0: only when the largest displacement exceeds skin / 2
  CellInsertion insertion = CellInsertion::counting;
  bool wall_list = true;  // test only the grains near a wall (false: every grain, every step)
  bool drift = true;      // rebuild on displacement relative to the grains' common drift
};

struct ParallelConfig {
  BackendKind backend = BackendKind::serial;
  int threads = 1;
  std::string schedule = "static";          // OpenMP: static | dynamic | guided
  int chunk = 0;                            // OpenMP chunk in blocks (0: default)
  std::string partitioner = "auto";         // TBB: auto | simple | static | affinity
  long grain = 256;                         // particles (or slots) per block
  ForceMode force_mode = ForceMode::slots;  // measured ~25 % faster than pair-twice (README)
  std::string simd = "auto";                // hot-loop kernels: auto | avx512 | avx2 | sse2 (bit-identical)
  // Run correct(n) and predict(n + 1) as one pass over the grains when no output reads the
  // state between them (Simulation::step; bit-identical either way).
  bool fuse = true;
  // A decomposed run (mpirun) cuts its domains again when the largest owned count exceeds the
  // mean by this fraction.
  double rebalance = 0.1;

  ExecutorOptions executor() const { return {backend, threads, schedule, chunk, partitioner}; }
};

struct OutputConfig {
  long every = 0;              // VTK frame every N steps (0: off)
  double interval = 0.0;       // or every this much simulated time
  double strobe_phase = -1.0;  // >= 0: one frame per shaking cycle at this phase in [0,1)
  bool contacts = true;        // write the contacts stream
  bool vtk = true;
  long checkpoint_every = 0;  // steps (0: off)
  double checkpoint_interval = 0.0;
  bool final_state = true;
};

struct ObserveConfig {
  int convection_nx = 0;  // > 0: accumulate the mean grain velocity on an nx x ny grid
  int convection_ny = 0;
  long convection_every = 10;    // sample every N steps (after shaking starts)
  double convection_phase = -1;  // >= 0: sample only near this phase (strobe)
  // >= 0: strobe.csv, one row per cycle at this phase (and strobe_field.csv on the convection grid)
  double strobe_phase = -1;
};

struct Config {
  SimulationConfig simulation;
  ParticlesConfig particles;
  MaterialConfig material;
  BoxConfig box;
  ShakingConfig shaking;
  std::array<double, 3> gravity{0.0, -1.0, 0.0};  // the z component is 0 in 2D
  NeighbourConfig neighbours;
  ParallelConfig parallel;
  OutputConfig output;
  ObserveConfig observe;
  std::string source;     // path of the file read ("" for text)
  std::string toml_text;  // the effective configuration after overrides, as TOML
};

}  // namespace grainflow
