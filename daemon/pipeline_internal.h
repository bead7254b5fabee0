// Private to the pipeline's files (pipeline.cpp and one file a thread:
// capture_thread.cpp, valuation_thread.cpp, spool_thread.cpp): clocks and
// constants they share.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>

namespace framescope::daemon::pipeline_internal {

using Clock = std::chrono::steady_clock;

inline std::int64_t SteadyNs(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

inline std::int64_t NowNs() {
  return SteadyNs(Clock::now());
}

// A maximum kept by one writer and read by any (relaxed: a statistic).
inline void StoreMax(std::atomic<std::uint64_t>& a, std::uint64_t v) {
  std::uint64_t cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

// Free space selection wants beyond the refused frame before it resumes
// on a disk that was full: the row, the WAL's growth, the next frames.
inline constexpr std::int64_t kResumeMarginBytes = 1 << 20;
// The longest a thread sleeps waiting for work: it beats at least this often.
inline constexpr auto kWaitSlice = std::chrono::milliseconds(100);

}  // namespace framescope::daemon::pipeline_internal
