// Layer-check canary: a core header that includes an engine header (must be reported).
#pragma once
#include "engine/sim/high.hpp"
