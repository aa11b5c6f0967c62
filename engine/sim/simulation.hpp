// One DEM simulation in D dimensions (instantiated for disks, D = 2, and, compile-checked, for
// spheres, D = 3): the state and the stages of one timestep (the paper's flowchart, the stage
// table of stages.hpp). Backends schedule the stages; they never change the math. What the
// stages do is split by job over files:
//   simulation.cpp  set-up, step(), predict / forces / correct
//   neighbours.cpp  candidate rebuilds, the drift-relative check, wall candidates, detect
//   walls.cpp       wall motion and wall contacts
//   observers.cpp   observables, energy budget, convection field, state hash, run-time guards
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "algorithms/detection/detection.hpp"
#include "engine/core/box.hpp"
#include "engine/core/executor.hpp"
#include "engine/core/pair_list.hpp"
#include "engine/core/particles.hpp"
#include "engine/sim/contact_model.hpp"
#include "engine/sim/kernels.hpp"
#include "engine/sim/options.hpp"
#include "engine/sim/stages.hpp"

namespace grainflow {

class StepRunner;

// The largest time step accepted without simulation.allow_large_dt, as a fraction of the
// shortest contact time (beyond it the explicit schemes lose stability).
inline constexpr double max_dt_fraction = 0.2;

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
  double wall_work = 0.0;       // work done by the walls on the grains
  double normal_damping = 0.0;  // dissipated in normal damping
  double tangential_damping = 0.0;
  double sliding = 0.0;  // dissipated in Coulomb sliding
  double rolling = 0.0;  // dissipated by a rolling-resistance law (its couple's work less its spring's energy)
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
  double intruder_x = 0.0, intruder_y = 0.0, intruder_z = 0.0, intruder_height = 0.0;  // height in mean diameters
  EnergyBudget energy;
  // What each wall receives from the grains (the reaction to its contact forces, so the floor
  // under a resting bed receives minus its weight), and the torque about the wall's midpoint
  // (z in 2D); ids as WallId.
  std::array<std::array<double, 3>, max_walls> wall_force{};
  std::array<std::array<double, 3>, max_walls> wall_torque{};
};

// Everything besides particles and the config that a checkpoint must restore.
struct DynamicState {
  long step = 0;
  double time = 0.0;
  long steps_since_rebuild = 0;
  long rebuilds = 0;
  EnergyBudget energy;
};

// Mean velocity on a grid (see ObserveConfig), accumulated by sample_convection.
struct ConvectionField {
  int nx = 0, ny = 0;
  double x0 = 0, y0 = 0, dx = 1, dy = 1;
  std::vector<double> vx, vy, count;
};

// The bed as the shaking starts (the end of the settle stage): see SimulationT::measure_bed.
struct BedStats {
  bool valid = false;
  long step = 0;
  double time = 0.0;
  double packing_fraction = 0.0;  // grain area (volume) in the band [2 d, h95 - 2 d] over its area
  double coordination = 0.0;      // 2 x grain-grain contacts / particles
  double surface_height = 0.0;    // h95 in small-grain diameters above the floor
  double kinetic_energy = 0.0;
  std::uint64_t contacts = 0;
  // The small grains' centre of mass above the floor: the strobe field's vertical reference
  // (NaN until measured; a format-3 checkpoint does not have it and takes the next strobe's).
  double cm_height = std::numeric_limits<double>::quiet_NaN();
};

// One row of strobe.csv: the bed once per shaking cycle at observe.strobe_phase.
struct StrobeRow {
  long step = 0, cycle = 0;
  double time = 0.0, phase = 0.0, floor_y = 0.0;
  double intruder_height = 0.0;  // the intruder's centre above the floor, small-grain diameters
  double surface_height = 0.0;   // h95: 95 % of the small grains' centres lie below it (same unit)
  double intruder_depth = 0.0;   // surface_height - intruder_height
  double kinetic_energy = 0.0;   // in the frame of the box
  std::uint64_t contacts = 0;
};

// State of the stroboscopic observer, kept in checkpoints: the index n of the next strobe (at
// Shaking::cycles(t) = strobe_phase + n), the first one's index, the small grains' positions
// at the last strobe (box frame: y from the floor) and the displacement field accumulated from
// one strobe to the next (ConvectionField, binned at the start of each displacement).
struct StrobeState {
  long next = 0, first = 0;
  std::uint8_t started = 0;
  BedStats bed;
};

template <int D>
class SimulationT;

// What a domain of a decomposed run (engine/sim/domains.hpp) does inside its step. In
// stage_neighbours, after predict: exchange() fills the ghosts' predicted x, v, w from their
// owners and returns the displacement box of every domain's owned grains (the rebuild check's
// input, the same on every domain); when that check asks for a rebuild, redistribute() gives
// the domain its new grains (owned and ghosts) through replace_particles, before the rebuild.
// With the energy budget on, after each step: owned() flags the grains whose terms this domain
// adds (its own, not the ghosts; every pair is in its lower id's row, which that grain's owner
// holds whole), share_velocities() gives the ghosts their owners' corrected velocities, and
// sum_exact() adds every domain's exact fixed-point sums, in place (the total is then the same
// on every domain, and a serial run's).
template <int D>
struct DomainHooks {
  virtual ~DomainHooks() = default;
  virtual void exchange(SimulationT<D>& sim, double* box, bool& bad) = 0;
  virtual void redistribute(SimulationT<D>& sim) = 0;
  virtual const std::uint8_t* owned() const = 0;
  virtual void sum_exact(std::int64_t* words, int count) = 0;
  // The ghosts' corrected velocities and spins from their owners (flat arrays, D and
  // rot_dofs<D> per grain): a ghost is corrected with an incomplete force, and the budget's
  // pair terms read both sides' velocities.
  virtual void share_velocities(double* v, double* w) = 0;
};

template <int D>
class SimulationT {
 public:
  static constexpr int dim = D;
  static constexpr int walls = wall_count<D>;
  using V = Vec<D>;
  using Field = ConvectionField;

  SimulationT(const Config& cfg, Particles<D> particles);
  ~SimulationT();
  SimulationT(const SimulationT&) = delete;
  SimulationT& operator=(const SimulationT&) = delete;

  // One timestep. fuse_next: nothing reads the state before the next step() (no output is due
  // after this step), so the corrector's pass also runs the next step's predictor on its block
  // while the grain is in cache, and the next step skips its predict stage. The results are
  // the same bits (each grain's predict reads only its own corrected state); between the two
  // calls the state is the predicted one (ahead() is true), which the observers refuse to read.
  // Not fused when parallel.fuse = false, or when a guard fired in the step's force stages
  // (so a failing step keeps its corrected state).
  void step(bool fuse_next = false);
  void run_stage(Stage s);
  bool ahead() const { return ahead_; }
  long fused_steps() const { return fused_steps_; }  // steps whose correct ran the next predict
  // Whether the simulation's own samplers (convection grid, strobe, settled-bed measure) read
  // the state after this step at this time: a step that no output reads may be fused.
  bool samples_at(long step, double time) const;
  // Its three parts: the convection grid (reads positions and velocities only), the strobe and
  // the settled-bed measure (read the contacts too).
  bool convection_due(long step, double time) const;
  bool strobe_due(double time) const;
  bool bed_due(double time) const;
  // Every reader of the state calls this: reading it after a fused step is a bug (logic_error).
  void require_current(const char* who) const;

  const Config& config() const { return cfg_; }
  const Derived& derived() const { return d_; }
  const Particles<D>& particles() const { return p_; }
  Particles<D>& particles_mut() { return p_; }
  const PairListT<D>& pairs() const { return *list_; }
  const Box<D>& box() const { return box_; }
  const ContactModel<D>& law() const { return *law_; }
  long step_count() const { return st_.step; }
  double time() const { return st_.time; }
  long rebuilds() const { return st_.rebuilds; }
  Executor& executor() { return *exec_; }
  const std::array<double, stage_count>& stage_seconds() const { return stage_seconds_; }
  const char* kernels_name() const { return isa_name(isa_); }  // "avx512", "avx2" or "sse2"
  std::string describe() const;                                // the start log line
  // Wall contacts of the current step: bit w of wall_contacts()[i] = grain i touches wall w.
  const std::vector<std::uint8_t>& wall_contacts() const { return wall_active_; }
  const Wall<D>& wall(int w) const { return walls_[static_cast<std::size_t>(w)]; }
  std::int32_t intruder() const { return intruder_; }
  // The force of each wall contact of grain i in the step: D doubles per wall id (zeros for a
  // grain that is no wall candidate).
  const double* wall_force_of(std::size_t i) const;
  // Set by a decomposed run's gathered view (Domain::gather_into) to the step's, before set_wall_state.
  std::vector<std::uint8_t>& wall_contacts_mut() { return wall_active_; }
  // Whether the pair list keeps each slot's force (slots mode, or frames in pair-twice mode).
  bool keeps_slot_forces() const;
  bool gathers() const;
  // Whether the pair list keeps each slot's fn and ft2 (frames, or a domain's gathered view),
  // and a library user's request for them (io::make_frame without VTK output, the Python
  // module's contacts()): from the next step on.
  bool keeps_contact_forces() const;
  void keep_contact_forces();
  // U summed by the forces (one tile per thread), no slot forces, no transpose (see the .cpp).
  bool direct_sums() const;
  std::size_t tile_count() const { return tiles_.row.empty() ? 1 : tiles_.row.size() - 1; }
  std::size_t tile_crossings() const { return tiles_.slot.size(); }

  // Observers (observers.cpp).
  Observables observe() const;
  std::uint64_t state_hash() const;
  std::size_t count_contacts() const;
  // Run-time guard: empty when the state is sane, else a message naming particle and step.
  std::string check_guards();
  void sample_convection();
  const Field& convection() const { return field_; }
  Field& convection_mut() { return field_; }
  // Stroboscopic observer (strobe.cpp), called after every step (and once at the start): true
  // when this step is the first at or after observe.strobe_phase in a new cycle; row is then
  // filled and the displacement field updated. With observe.strobe_phase < 0 or no shaking:
  // never.
  bool sample_strobe(StrobeRow& row);
  // The bed at the first step at or after the shaking start: true once, when measured.
  bool measure_bed_if_due();
  const BedStats& bed() const { return strobe_.bed; }
  const Field& strobe_field() const { return strobe_field_; }
  Field& strobe_field_mut() { return strobe_field_; }
  StrobeState& strobe_state() { return strobe_; }
  const StrobeState& strobe_state() const { return strobe_; }
  std::vector<V>& strobe_positions() { return strobe_prev_; }
  const std::vector<V>& strobe_positions() const { return strobe_prev_; }

  // Checkpoint access (engine/io/checkpoint).
  DynamicState& dynamic_state() { return st_; }
  // The law's history of grain i's wall contacts: history_stride doubles per wall id, 2 D walls
  // (zeros for a grain that is no wall candidate); and of every grain, in id order (a copy: the
  // engine keeps them for the wall candidates only, see update_wall_list).
  const double* wall_history_of(std::size_t i) const;
  std::vector<double> wall_history() const;
  // Every grain's wall springs (and, for a gathered view, the step's wall forces: D per grain
  // and wall id), in id order, as wall_history() gives them; the wall contact bits first.
  void set_wall_state(const std::vector<double>& history, const std::vector<double>* forces = nullptr);
  std::vector<V>& reference_positions() { return x_ref_; }
  PairListT<D>& pair_list_mut() { return *list_; }
  void after_restore();  // rebuild adjacency etc. after the pair list was restored
  // A saved state on this simulation's grains (a checkpoint, a decomposed run gathered on rank 0,
  // another configuration's simulation): the candidate list with its histories, the wall
  // histories, the reference positions and the counters; then after_restore().
  void restore(std::vector<std::uint32_t> row, std::vector<std::uint32_t> partner, std::vector<double> history,
               std::vector<double> wall_history, std::vector<V> x_ref, const DynamicState& st);

  // Domain decomposition (engine/sim/domains.hpp). A domain's simulation is built with every
  // grain (so that dt, t_c and the walls are the serial run's), then domain_start() hands it
  // its own grains and ghosts (hooks->redistribute) and rebuilds its list.
  void set_domain_hooks(DomainHooks<D>* hooks) { hooks_ = hooks; }
  void domain_start();
  // The grains of the domain from now on, in ascending id, with each grain's wall history (the
  // law's history_stride doubles per wall) and wall contact bits, and a pair list over them
  // whose history_old holds every pair's history (rows and partners in the new indices). The
  // next rebuild merges from it. Everything else per grain is rebuilt or per step. Swapped in:
  // the arguments come back holding the previous grains' buffers (for reuse).
  void replace_particles(Particles<D>& p, std::vector<double>& wall_history, std::vector<std::uint8_t>& wall_active,
                         PairListT<D>& old_list);

 private:
  void stage_walls();
  void stage_predict();
  void stage_neighbours();
  void stage_detect();
  void stage_forces();  // the pairs' and the walls' (wall_forces_of in each block)
  WallForceArgs<D> wall_force_args();
  void wall_forces_of(const WallForceArgs<D>& a, std::size_t b, std::size_t e);
  void stage_correct();
  CorrectArgs<D> correct_args(double dt);
  void correct_blocks(double dt);  // the corrector's pass over every block (no predict, no orientation)
  void initial_accelerations();    // velocity Verlet at step 0: a(0) from the start state
  PredictArgs predict_args();
  void reset_displacement_box();
  void predict_block(const PredictArgs& a, std::size_t b, std::size_t e);
  void rebuild(double skin);
  void build_tiles();  // after each new list: the tiles and their crossings (direct sums, threads > 1)
  bool tile_forces(const SlotForceArgs<D>& a, const WallForceArgs<D>& wa, std::size_t t);
  void tile_rest(const CorrectArgs<D>& ca, const PredictArgs& pa, std::size_t t);
  void correct_range(const CorrectArgs<D>& a, std::size_t b, std::size_t e);
  PredictArgs fused_predict_args();
  void predict_fused(const PredictArgs& pa, std::size_t b, std::size_t e);
  void for_grains(LoopSite site, FunctionRef<void(std::size_t, std::size_t)> body);
  void set_pair_constants(PairListT<D>& l);  // the law's per-pair constants after a rebuild
  void accumulate_budget();                  // after correct: the step's wall work and dissipation
  void update_wall_list();                   // in stage_neighbours: grains that may touch a wall
  // The per-(candidate, wall) arrays moved to the candidates `next` (ascending ids; replaces
  // wall_list_): a grain in both keeps its rows, a new one gets zeros and its wall constants.
  void remap_wall_rows(std::vector<std::uint32_t>& next);
  std::int64_t wall_row_of(std::size_t i) const { return wall_list_all_ ? static_cast<std::int64_t>(i) : wall_row_[i]; }
  void initial_contacts();  // contact flags of the start state (trace row 0, frame 0)
  SlotOutputs<D> slot_outputs(PairListT<D>& l);

  Config cfg_;
  Derived d_;
  Particles<D> p_;
  Box<D> box_;
  std::unique_ptr<Executor> exec_;
  std::unique_ptr<ContactModel<D>> law_;
  const StateKernels<D>* state_kernels_ = nullptr;
  Isa isa_ = Isa::sse2;
  std::unique_ptr<StepRunner> runner_;
  std::unique_ptr<PairListT<D>> list_, next_;
  std::unique_ptr<PairListT<D>> springs_;  // at a rebuild: the replaced list's loaded springs (compact_history)
  std::unique_ptr<CellGrid<D>> grid_;
  std::vector<V> x_ref_;
  // Per (wall candidate, wall id), in the order of wall_list_ (every grain when wall_list_all_):
  // a grain that is no candidate touches no wall and has zero springs and forces (see
  // update_wall_list), so only the candidates' rows are kept (memory: 10^6 spheres in 3D, 330 MB
  // for six walls per grain). wall_force_ and the wall_bud_ arrays likewise.
  std::vector<double> wall_history_;           // history_stride per (candidate, wall)
  std::vector<double> wall_constants_;         // constant_stride per (candidate, wall): each wall's law
  std::vector<std::int32_t> wall_row_;         // per grain: its row (index in wall_list_), or -1
  std::vector<double> wall_zeros_;             // one grain's zero springs or forces (wall_history_of)
  std::vector<std::uint32_t> wall_list_next_;  // update_wall_list's scratch
  std::vector<double> wall_scratch_;
  std::vector<V> wall_scratch_v_;
  std::vector<V> f_wall_;
  std::vector<Spin<D>> tau_wall_;
  std::vector<V> u_f_;  // direct_sums: U of the step per particle
  std::vector<Spin<D>> u_t_;
  // Direct sums with several threads: the rows cut into one tile per thread (balanced by
  // candidates), each summing U itself for the pairs inside it. A pair whose higher id is in a
  // later tile (a crossing) is evaluated first, in parts that any tile may claim (state: 2 epoch
  // claimed, 2 epoch + 1 done in the epoch-th forces stage), and each tile waits for the parts
  // it reads; see stage_forces. Rebuilt with the list (build_tiles).
  struct Tiles {
    std::vector<std::uint32_t> row;       // T + 1 row boundaries (empty: one tile)
    std::vector<std::uint32_t> cross;     // T + 1: the first crossing (cross index) of each tile's rows
    std::vector<std::uint32_t> in;        // T + 1: each tile's range of `into`
    std::vector<std::uint32_t> slot;      // per crossing, in row and slot order: its slot
    std::vector<std::uint32_t> from_row;  // and its row (the lower id)
    std::vector<std::uint64_t> into;      // (higher id << 32 | cross index), ascending
    std::vector<double> f, tlo, thi;      // per crossing: D, rot_dofs, rot_dofs (SlotForceArgs::cross_f)
    // The balance: each tile's own work (its rows' forces and their correct) in seconds, summed
    // over a step (`step`), the fastest step since the last build kept (`best`: a step in which
    // the VM took the core away counts for nothing); the next build cuts the rows so that the
    // tiles' predicted times (each tile's time per unit of weight, candidates + rows) agree.
    std::vector<double> step, best, weight;
    std::vector<std::uint32_t> old_row;  // build_tiles' scratch: the last cut
    std::size_t part = 1;                // crossings per part
    std::unique_ptr<std::atomic<std::uint64_t>[]> state;
    std::size_t states = 0;
    std::uint64_t epoch = 0;
    // A fused tiled step (tile_rest): the tiles that began their forces and finished them; a
    // tile whose predict could not wait for the others (pending, see tile_rest); each tile's
    // correct-and-predict seconds (booked to the correct stage).
    std::atomic<std::size_t> started{0}, forced{0};
    std::vector<std::uint8_t> pending;
    std::vector<double> rest_seconds;
  } tiles_;
  // stage_forces ran this step's correct and predict inside its tiles (stage_correct: nothing left).
  bool corrected_in_tiles_ = false;
  double moved_to_correct_ = 0.0;          // seconds of the forces stage that were the tiles' correct
  std::vector<double> wall_power_;         // per particle: F_wall . v_wall (energy budget)
  std::vector<double> wall_force_;         // D per (candidate, wall) contact, for the outputs only
  std::vector<std::uint8_t> wall_active_;  // bit w: touching wall w
  // Wall candidates (ascending id): every grain that may touch a wall before the list is
  // rebuilt; see update_wall_list. wall_list_all_: no list, every grain is tested.
  std::vector<std::uint32_t> wall_list_;
  // Per candidate: the walls it may touch (WallForceArgs::near), from update_wall_list's build
  // (remap_wall_rows empties it: a list built elsewhere has none, and every wall is tested).
  std::vector<std::uint8_t> wall_near_, wall_near_next_;
  bool wall_list_all_ = false, wall_list_stale_ = true;
  std::array<double, walls> wall_ref_offset_{};  // each wall's offset along its normal at the build
  // Energy budget of the wall contacts (2 D per candidate), as PairList::bud_* for pairs.
  std::vector<double> wall_bud_dn_, wall_bud_ds_, wall_bud_delta_;
  std::vector<double> wall_bud_dr_;  // a rolling law's dissipation of the step (empty for the others)
  std::vector<V> wall_bud_ft_;
  std::vector<std::uint8_t> wall_sliding_;
  std::array<Wall<D>, walls> walls_{};
  std::array<double, stage_count> stage_seconds_{};
  DynamicState st_;
  std::size_t grain_ = 256;
  // Bounding box of the displacements from x_ref, as maxima of (-min d_0, max d_0, ...,
  // |d|^2), filled by predict; bad: a non-finite displacement. One box per thread of the
  // backend (Executor::thread_index), each on its own cache lines, folded at the check: shared
  // atomics were written by both threads' blocks at every step (contended compare-exchanges on
  // one line). A maximum is the same in any order.
  struct alignas(64) DisplacementBox {
    std::array<std::atomic<double>, displacement_box_size<D>> v{};
    std::atomic<bool> bad{false};
  };
  std::vector<DisplacementBox> disp_box_;
  // step(true): fuse_ asks stage_correct to predict too; ahead_: it did, the next predict is done.
  bool fuse_ = false, ahead_ = false;
  // Velocity Verlet's first half kick needs a(0) = F(x(0), v(0)) / m: a fresh run (step 0, not
  // restored from a checkpoint, which carries its accelerations) computes it before its first
  // step.
  bool start_accelerations_ = false;
  bool keep_contact_forces_ = false;
  DomainHooks<D>* hooks_ = nullptr;
  long fused_steps_ = 0;
  std::vector<V> v_seen_;                            // energy budget of a fused step: the corrected velocities
  std::vector<Spin<D>> w_seen_;                      // and spins, which the fused predict has moved on
  V drift_ = V::Zero();                              // common displacement subtracted by the check
  V wall_ref_drift_ = V::Zero();                     // drift_ when the wall list was built
  std::atomic<int> guard_flag_{0};                   // set (relaxed) by kernels on NaN / overlap / escape
  std::uint64_t guard_escaped_ = ~std::uint64_t{0};  // (particle << 8 | wall) escaped (atomic_ref)
  std::int32_t intruder_ = -1;
  std::vector<__int128> budget_partial_;  // accumulate_budget: 5 exact sums per chunk of particles
  static constexpr std::size_t budget_chunk = 256;
  Field strobe_field_;
  StrobeState strobe_;
  std::vector<V> strobe_prev_;           // positions at the last strobe (box frame, bed's cm at cm_height)
  mutable std::vector<double> scratch_;  // heights for the surface quantile (no allocation per cycle)
  double small_diameter_ = 0.0;          // mean diameter of the small grains
  double bed_cm_height() const;          // the small grains' mean height above the floor
  double surface_h95() const;            // h95 above the floor (length)
  Field field_;
};

using Simulation = SimulationT<2>;

// FNV-1a of the bit patterns of every particle's x, v, angle, w (and the orientation in 3D), in
// index order: SimulationT::state_hash, and a decomposed run's over its grains in id order.
template <int D>
std::uint64_t particle_state_hash(const Particles<D>& p);

enum GuardBits : int { guard_nan = 1, guard_overlap = 2, guard_escape = 4 };

}  // namespace grainflow
