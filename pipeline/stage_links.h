// What the pipeline's three stages share (pipeline.h): the pool of frame
// slots and the JPEG buffers, the rings and notifiers that hand them from
// one stage to the next, the stop and done flags, the counters, the
// liveness beats, the first error, and the FL-MMD reference the valuation
// stage hands to the spool stage once. Private to pipeline/.
//
// Everything here is either constant after construction, or an atomic
// whose every access says its order, or behind its own mutex. A slot or a
// buffer belongs to one stage at a time: the one that popped its index from
// a ring (the rings' and the pool's memory orders are in ipc/spsc_ring.h and
// ipc/frame_pool.h).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/hal/frame.h"
#include "framescope/ipc/frame_pool.h"
#include "framescope/ipc/notifier.h"
#include "framescope/ipc/spsc_ring.h"
#include "framescope/pipeline/counters.h"
#include "framescope/store/store.h"

namespace framescope::pipeline::internal {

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
// Selected frames in flight between the valuation and the spool stage.
inline constexpr std::size_t kSpoolQueueFrames = 16;
// How often the valuation stage hands its kernel statistics over to be
// saved, in frames valued: about 9 s at 30 fps, one small row each time.
inline constexpr std::uint64_t kStatisticsEveryFrames = 256;

enum class Stage { kCapture = 0, kValuation = 1, kSpool = 2 };
inline constexpr int kStages = 3;
const char* StageName(Stage stage);

// A selected frame on its way to the store: its JPEG is jpegs[buffer].
struct SpoolItem {
  std::uint32_t buffer = 0;
  std::uint32_t bytes = 0;
  store::FrameRecord record;
  std::int64_t scored_ns = 0;    // steady clock when the decision was made
  std::int64_t captured_ns = 0;  // steady clock when the camera captured it
};

class StageLinks {
 public:
  // `pool_slots` frames of `frame_size`; `jpeg_buffers` JPEG buffers (every
  // frame the selector may hold, the spool queue, two being encoded).
  StageLinks(const config::Config& config, cv::Size frame_size, std::size_t pool_slots,
             std::size_t jpeg_buffers, ipc::Notifier to_valuation_notify,
             ipc::Notifier to_spool_notify, ipc::Notifier slot_freed_notify);

  // A loop iteration of `stage` finished (relaxed: a liveness timestamp
  // orders nothing). Where the test fault switch says so, it never returns.
  void Beat(Stage stage);
  // Every stage's beat set to now (before the threads start).
  void ResetBeats();
  // The name of a stage still running whose last beat is older than `deadline`.
  const char* StuckStage(std::chrono::milliseconds deadline) const;
  // Before Start: `stage` stops beating once `after` has passed.
  void SetTestHang(Stage stage, std::chrono::milliseconds after);

  // The first fatal error wins; every stage is asked to stop.
  void Fail(Status s);
  Status error() const;
  void RequestStop() {
    // release: pairs with each loop's acquire load (nothing else to see; cheap).
    stop_requested.store(true, std::memory_order_release);
  }
  bool stop_requested_now() const { return stop_requested.load(std::memory_order_acquire); }

  // Constant after construction; every stage reads it.
  const config::Config config;

  // Handed between the stages through the rings.
  ipc::FramePool<hal::Frame> pool;
  std::vector<std::vector<std::uint8_t>> jpegs;  // fixed count, reused
  ipc::SpscRing<ipc::SlotIndex> to_valuation;    // capture -> valuation
  ipc::Notifier to_valuation_notify;
  ipc::SpscRing<SpoolItem> to_spool;  // valuation -> spool
  ipc::Notifier to_spool_notify;
  ipc::SpscRing<std::uint32_t> spool_returns;  // spool -> valuation: buffers it is done with
  ipc::Notifier slot_freed_notify;  // pace = "max": capture waits for a slot instead of skipping

  // Each set once by the stage it names when its loop ends, with release;
  // read with acquire by the next stage and the owner.
  std::atomic<bool> stop_requested{false};
  std::atomic<bool> capture_done{false};
  std::atomic<bool> valuation_done{false};
  std::atomic<bool> spool_done{false};
  Counters counters;  // atomics: each written by one stage, read by any

  // The FL-MMD reference rows: written once by the valuation stage before
  // its release store of reference_ready, read by the spool stage after its
  // acquire exchange of it.
  std::vector<double> reference_rows;
  std::atomic<bool> reference_ready{false};

  // The scorer's kernel statistics, handed over for the spool stage to save
  // (kernel_statistics.h): the valuation stage copies them in every
  // kStatisticsEveryFrames frames and as it ends, the spool stage copies
  // them out when `statistics_fresh`. Both under statistics_mu; the vectors
  // keep the scorer's width, so neither copy allocates after the first.
  std::mutex statistics_mu;
  store::SavedStatistics statistics;  // guarded by statistics_mu
  bool statistics_fresh = false;      // guarded by statistics_mu

 private:
  std::array<std::atomic<std::int64_t>, kStages> beat_ns_{};  // steady clock
  int hang_stage_ = -1;                                       // constant after Start
  std::int64_t hang_after_ns_ = 0;
  mutable std::mutex error_mu_;
  Status error_;  // guarded by error_mu_
};

}  // namespace framescope::pipeline::internal
