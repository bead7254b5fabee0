// Counts every C++ heap allocation (operator new) of the benchmark process,
// so BM_Pipeline can report allocations per frame in steady state. malloc
// calls from C libraries (FFmpeg, libjpeg, SQLite) are not counted.
#pragma once

#include <cstdint>

namespace framescope::bench {

std::uint64_t AllocationsSoFar();

}  // namespace framescope::bench
