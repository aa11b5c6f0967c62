#include "engine/core/version.hpp"

#include "grainflow_git_commit.hpp"  // generated at build time (tools/cmake/git_commit.cmake)

#ifndef GRAINFLOW_VERSION_STRING
#error "GRAINFLOW_VERSION_STRING is set by CMake"
#endif

namespace grainflow {

const char* version() { return GRAINFLOW_VERSION_STRING; }
const char* build_commit() { return GRAINFLOW_GIT_COMMIT; }

}  // namespace grainflow
