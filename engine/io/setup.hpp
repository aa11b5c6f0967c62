// Initial particles: from the generator of [particles] or from a CSV file, validated against
// the box (inside, not overlapping) before anything is written.
#pragma once

#include <iosfwd>
#include <string>

#include "engine/core/particles.hpp"
#include "engine/io/config.hpp"

namespace grainflow {

// The particles of a configuration in D dimensions (simulation.dimension).
template <int D>
Particles<D> make_particles_d(const Config& cfg);
inline Particles<2> make_particles(const Config& cfg) { return make_particles_d<2>(cfg); }
// CSV with header columns x,y,radius and optional vx,vy,omega (any order); in 3D x,y,z,radius
// and optional vx,vy,vz,wx,wy,wz. A column of the other dimension is an error.
// A `material` column (names of cfg's materials) needs materials; its rows then take their
// material's density when it has one.
template <int D>
Particles<D> read_particle_csv_d(const std::string& path, double density, const MaterialConfig* materials = nullptr);
inline Particles<2> read_particle_csv(const std::string& path, double density) {
  return read_particle_csv_d<2>(path, density);
}
// The same from the file's text; name stands for the file in messages (name:line: ...).
template <int D>
Particles<D> read_particle_csv_text_d(const std::string& text, const std::string& name, double density,
                                      const MaterialConfig* materials = nullptr);
inline Particles<2> read_particle_csv_text(const std::string& text, const std::string& name, double density) {
  return read_particle_csv_text_d<2>(text, name, density);
}
// The same from a stream, read line by line (read_particle_csv_d streams the file through it).
template <int D>
Particles<D> read_particle_stream_d(std::istream& in, const std::string& name, double density,
                                    const MaterialConfig* materials = nullptr);
// Throws InputError for a particle outside the enabled walls or overlapping another by more
// than particles.max_start_overlap of the smaller radius.
template <int D>
void validate_particles(const Particles<D>& p, const Config& cfg);

}  // namespace grainflow
