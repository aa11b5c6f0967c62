// One DEM simulation of 2D disks: the state, the stages of one timestep (the paper's
// flowchart), and the observables. Backends schedule the stages; they never change the math.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "algorithms/detection/detection.hpp"
#include "engine/box.hpp"
#include "engine/config.hpp"
#include "engine/executor.hpp"
#include "engine/io/frame.hpp"
#include "engine/pair_list.hpp"
#include "engine/particles.hpp"

namespace grainflow {

enum class Stage : int { walls, predict, neighbours, detect, forces, wall_forces, correct, count };
inline constexpr std::array<const char*, static_cast<int>(Stage::count)> stage_names{
    "walls", "predict", "neighbours", "detect", "forces", "wall_forces", "correct"};

class StepRunner;

// Derived run constants, logged at start.
struct Derived {
  double dt = 0.0;
  double collision_time = 0.0;  // pi / omega_0 for the two lightest grains
  double collision_time_wall = 0.0;
  double amplitude = 0.0, omega = 0.0, gamma = 0.0, g = 0.0, period = 0.0;
  double skin = 0.0;
  double mean_diameter = 0.0;
};

struct EnergyBudget {
  double wall_work = 0.0;      // work done by the walls on the grains
  double normal_damping = 0.0; // dissipated in normal damping
  double tangential_damping = 0.0;
  double sliding = 0.0;        // dissipated in Coulomb sliding
};

struct Observables {
  long step = 0;
  double time = 0.0;
  double kinetic = 0.0, potential = 0.0, elastic = 0.0;
  std::size_t contacts = 0, wall_contacts = 0, sliding = 0;
  double floor_y = 0.0;
  long cycle = 0;
  double phase = 0.0;
  bool has_intruder = false;
  double intruder_x = 0.0, intruder_y = 0.0, intruder_height = 0.0;  // height in mean diameters
  EnergyBudget energy;
};

// Everything besides particles and the config that a checkpoint must restore.
struct DynamicState {
  long step = 0;
  double time = 0.0;
  long steps_since_rebuild = 0;
  long rebuilds = 0;
  EnergyBudget energy;
};

class Simulation {
 public:
  Simulation(const Config& cfg, Particles<2> particles);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  void step();
  void run_stage(Stage s);

  const Config& config() const { return cfg_; }
  const Derived& derived() const { return d_; }
  const Particles<2>& particles() const { return p_; }
  Particles<2>& particles_mut() { return p_; }
  const PairList& pairs() const { return *list_; }
  const Box& box() const { return box_; }
  long step_count() const { return st_.step; }
  double time() const { return st_.time; }
  long rebuilds() const { return st_.rebuilds; }
  Executor& executor() { return *exec_; }
  const std::array<double, static_cast<int>(Stage::count)>& stage_seconds() const { return stage_seconds_; }

  Observables observe();
  std::uint64_t state_hash() const;
  std::size_t count_contacts() const;
  io::Frame frame();
  std::string describe() const;  // the start log line
  const char* kernels_name() const;  // "avx2" or "sse2"

  // Checkpoint access (engine/io/checkpoint).
  DynamicState& dynamic_state() { return st_; }
  std::vector<Vec<2>>& wall_springs() { return wall_spring_; }
  std::vector<Vec<2>>& reference_positions() { return x_ref_; }
  PairList& pair_list_mut() { return *list_; }
  void after_restore();  // rebuild adjacency etc. after the pair list was restored

  // Run-time guard: empty when the state is sane, else a message naming particle and step.
  std::string check_guards();

  // Convection field accumulation (mean velocity on a grid), see ObserveConfig.
  void sample_convection();
  struct Field {
    int nx = 0, ny = 0;
    double x0 = 0, y0 = 0, dx = 1, dy = 1;
    std::vector<double> vx, vy, count;
  };
  const Field& convection() const { return field_; }
  Field& convection_mut() { return field_; }

 private:
  void stage_walls();
  void stage_predict();
  void stage_neighbours();
  void stage_detect();
  void stage_forces();
  void stage_wall_forces();
  void stage_correct();
  void forces_slots();
  void forces_pair_twice();
  void rebuild(double skin);
  void set_damping(PairList& l);  // per-pair gamma_n after a rebuild
  void accumulate_budget();       // after correct: the step's wall work and dissipation
  void update_wall_list();        // in stage_neighbours: grains that may touch a wall

  Config cfg_;
  Derived d_;
  Particles<2> p_;
  Box box_;
  std::unique_ptr<Executor> exec_;
  const struct Kernels* kernels_ = nullptr;
  std::unique_ptr<StepRunner> runner_;
  std::unique_ptr<PairList> list_, next_;
  std::unique_ptr<CellGrid> grid_;
  std::vector<Vec<2>> x_ref_;
  std::vector<Vec<2>> wall_spring_;   // 4 per particle
  std::vector<Vec<2>> f_wall_;
  std::vector<double> tau_wall_;
  std::vector<double> wall_power_;    // per particle: F_wall . v_wall (energy budget)
  std::vector<std::uint8_t> wall_active_;  // bit w: touching wall w
  std::vector<double> gamma_wall_;    // per particle: gamma_n against a wall
  // Wall candidates (ascending id): every grain that may touch a wall before the list is
  // rebuilt; see update_wall_list. wall_list_all_: no list, every grain is tested.
  std::vector<std::uint32_t> wall_list_;
  bool wall_list_all_ = false, wall_list_stale_ = true;
  std::array<double, 4> wall_ref_offset_{};  // each wall's offset along its normal at the build
  // Energy budget of the wall contacts (4 per particle), as PairList::bud_* for pairs.
  std::vector<double> wall_bud_dn_, wall_bud_ds_;
  std::vector<Vec<2>> wall_bud_ft_;
  std::vector<std::uint8_t> wall_sliding_;
  std::array<Wall<2>, 4> walls_{};
  std::array<double, static_cast<int>(Stage::count)> stage_seconds_{};
  DynamicState st_;
  std::size_t grain_ = 256;
  // Bounding box of the displacements from x_ref, as maxima of (-min dx, max dx, -min dy,
  // max dy, |d|^2), filled by predict; disp_bad_: a non-finite displacement.
  std::array<std::atomic<double>, 5> disp_box_{};
  std::atomic<bool> disp_bad_{false};
  Vec<2> drift_ = Vec<2>::Zero();           // common displacement subtracted by the check
  Vec<2> wall_ref_drift_ = Vec<2>::Zero();  // drift_ when the wall list was built
  std::atomic<int> guard_flag_{0};  // set (relaxed) by kernels on NaN / overlap / escape
  std::atomic<std::uint64_t> guard_escaped_{~std::uint64_t{0}};  // (particle << 8 | wall) escaped
  std::int32_t intruder_ = -1;
  Field field_;
};

}  // namespace grainflow
