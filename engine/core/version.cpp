#include "engine/core/version.hpp"

#ifndef GRAINFLOW_VERSION_STRING
#error "GRAINFLOW_VERSION_STRING is set by CMake"
#endif

namespace grainflow {

const char* version() { return GRAINFLOW_VERSION_STRING; }

}  // namespace grainflow
