// The stages of one timestep, the paper's flowchart as data: each stage's name and the stages
// it must follow. The serial and OpenMP runners run the table in order (it is listed in a
// valid order); the TBB runner builds its flow graph from the same edges:
//
//   start -+- predict -- neighbours -- detect --+- forces -- correct
//          +- walls ----------------------------+
//
// forces computes the pair forces and the wall forces of each block: the wall candidates of a
// block of grains are a range of the (ascending) wall candidate list, and a grain's wall forces
// are its own, so they ride in the pair loop's blocks instead of a loop of their own (about
// 200 candidates on the shaken sample: one serial block while the other threads waited).
//
// A fused step (Simulation::step(true), when no output reads the state after it) keeps this
// graph: its correct node also runs the next step's predictor on each block, and the next
// step's predict node returns at once. Same bits, one pass over the grains fewer per step.
#pragma once

#include <array>
#include <cstddef>
#include <utility>

namespace grainflow {

enum class Stage : int { walls, predict, neighbours, detect, forces, correct, count };
inline constexpr std::size_t stage_count = static_cast<std::size_t>(Stage::count);

struct StageInfo {
  Stage stage;
  const char* name;
  const char* does;
  std::array<Stage, 2> after;  // the first `after_count` entries
  int after_count;
};

inline constexpr std::array<StageInfo, stage_count> stage_table{{
    {Stage::walls, "walls", "move the walls to t + dt", {}, 0},
    {Stage::predict, "predict", "predict positions and velocities at t + dt", {}, 0},
    {Stage::neighbours,
     "neighbours",
     "rebuild the candidate pairs when a grain moved half a skin",
     {Stage::predict},
     1},
    {Stage::detect, "detect", "find the touching pairs among the candidates", {Stage::neighbours}, 1},
    {Stage::forces,
     "forces",
     "contact forces and torques of the pairs and the walls",
     {Stage::detect, Stage::walls},
     2},
    {Stage::correct, "correct", "sum the forces, correct the state at t + dt", {Stage::forces}, 1},
}};

inline constexpr const char* stage_name(Stage s) { return stage_table[static_cast<std::size_t>(s)].name; }

// The paper's five routines from the stage seconds (summary.json "stages"): wall motion counts
// in predict (wall forces are in forces).
inline std::array<std::pair<const char*, double>, 5> paper_stages(const std::array<double, stage_count>& st) {
  auto at = [&](Stage s) { return st[static_cast<std::size_t>(s)]; };
  return {{{"predict", at(Stage::predict) + at(Stage::walls)},
           {"neighbours", at(Stage::neighbours)},
           {"detect", at(Stage::detect)},
           {"forces", at(Stage::forces)},
           {"correct", at(Stage::correct)}}};
}

// The table lists every stage after the stages it follows (checked at compile time), so running
// it in order is a valid schedule.
constexpr bool stage_table_is_ordered() {
  for (std::size_t k = 0; k < stage_count; ++k) {
    if (static_cast<std::size_t>(stage_table[k].stage) != k) return false;
    for (int a = 0; a < stage_table[k].after_count; ++a)
      if (static_cast<std::size_t>(stage_table[k].after[static_cast<std::size_t>(a)]) >= k) return false;
  }
  return true;
}
static_assert(stage_table_is_ordered());

}  // namespace grainflow
