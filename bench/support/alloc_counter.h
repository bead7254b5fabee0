// Counts every C++ heap allocation (operator new, new[]) of the process that
// links this object library (framescope_alloc_counter), and the largest:
// framescope-bench's allocs_per_frame, the tests that expect zero allocations
// after warm-up, and the parser tests that expect a declared size never to be
// allocated before it is checked. It replaces the global operator new, so link it only into
// binaries of their own. malloc calls from C libraries (FFmpeg, libjpeg,
// SQLite) are not counted.
#pragma once

#include <cstddef>
#include <cstdint>

namespace framescope::bench {

std::uint64_t AllocationsSoFar();

// The largest single allocation, in bytes, since the last call; starts the
// next period at 0. Thread-safe.
std::size_t ResetLargestAllocationBytes();

}  // namespace framescope::bench
