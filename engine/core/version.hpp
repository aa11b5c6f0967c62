// The library's version (the CMake project version), recorded in summaries and manifests.
#pragma once

namespace grainflow {

const char* version();

}  // namespace grainflow
