// "Did you mean": the closest of a list of names to a misspelt word (Levenshtein distance),
// for the messages of the command line and the config reader.
#pragma once

#include <string>
#include <vector>

namespace grainflow {

std::size_t edit_distance(const std::string& a, const std::string& b);

// " (did you mean NAME?)" for the closest name within max(2, |word| / 3) edits, else "".
std::string did_you_mean(const std::string& word, const std::vector<std::string>& names);

}  // namespace grainflow
