// Counts every C++ heap allocation (operator new, new[]) of the process that
// links this object library (framescope_alloc_counter): framescope-bench's
// allocs_per_frame and the tests that expect zero allocations after
// warm-up. It replaces the global operator new, so link it only into
// binaries of their own. malloc calls from C libraries (FFmpeg, libjpeg,
// SQLite) are not counted.
#pragma once

#include <cstdint>

namespace framescope::bench {

std::uint64_t AllocationsSoFar();

}  // namespace framescope::bench
