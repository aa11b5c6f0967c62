// The library's version (the CMake project version), recorded in summaries and manifests.
#pragma once

namespace grainflow {

const char* version();
// `git describe --always --dirty` of the tree the binary was built from ("unknown" outside git).
const char* build_commit();

}  // namespace grainflow
