// Initial particles: from the generator of [particles] or from a CSV file, validated against
// the box (inside, not overlapping) before anything is written.
#pragma once

#include <string>

#include "engine/core/particles.hpp"
#include "engine/io/config.hpp"

namespace grainflow {

Particles<2> make_particles(const Config& cfg);
// CSV with header columns x,y,radius and optional vx,vy,omega (any order).
Particles<2> read_particle_csv(const std::string& path, double density);
// The same from the file's text; name stands for the file in messages (name:line: ...).
Particles<2> read_particle_csv_text(const std::string& text, const std::string& name, double density);
// Throws InputError for a particle outside the enabled walls or overlapping another by more
// than particles.max_start_overlap of the smaller radius.
void validate_particles(const Particles<2>& p, const Config& cfg);

}  // namespace grainflow
