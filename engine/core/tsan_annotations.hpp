// Happens-before annotations for ThreadSanitizer. Debian's libtbb.so is not instrumented, so
// the ordering that TBB itself guarantees (a parallel_for's blocks after its start and before
// its return, flow-graph successors after their predecessors) is invisible to TSan. The
// backends mark those edges explicitly; outside a TSan build these are no-ops.
#pragma once

#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
namespace grainflow {
inline void hb_release(void* sync) { __tsan_release(sync); }
inline void hb_acquire(void* sync) { __tsan_acquire(sync); }
}  // namespace grainflow
#else
namespace grainflow {
inline void hb_release(void*) {}
inline void hb_acquire(void*) {}
}  // namespace grainflow
#endif
