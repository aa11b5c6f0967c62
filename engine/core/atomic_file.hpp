// The one way grainflow replaces a file: write PATH.tmp, fsync it, rename it over PATH, fsync
// the directory. A crash leaves either the old or the new file, never a half-written one.
#pragma once

#include <string>
#include <string_view>

namespace grainflow {

// Throws IoError naming the file on any failure (the .tmp is removed).
void write_file_atomically(const std::string& path, std::string_view data);

// write(2) of all n bytes, retrying on EINTR; throws IoError naming path.
void write_all(int fd, const char* data, std::size_t n, const std::string& path);

}  // namespace grainflow
