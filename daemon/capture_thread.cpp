// The pipeline's capture thread (pipeline.h): frames from the source into
// free pool slots, their indices to the valuation thread; the camera's
// losses and reopenings to the journal.
#include "log.h"
#include "message_ids.h"
#include "pipeline.h"
#include "pipeline_internal.h"

namespace framescope::daemon {

using pipeline_internal::Clock;
using pipeline_internal::kWaitSlice;

void Pipeline::CaptureLoop() {
  const auto every = static_cast<std::uint64_t>(config_.valuation.score_every);
  const bool wait_for_slots = config_.camera.pace == config::Pace::kMax;
  const bool file_source = config_.camera.source.rfind("v4l2:", 0) != 0;
  std::uint64_t read = 0;
  std::optional<ipc::SlotIndex> slot;  // held across failed reads: only valuation releases slots
  // acquire: pairs with RequestStop's release store (nothing else to see; cheap).
  while (!stop_requested_.load(std::memory_order_acquire)) {
    Beat(kCapture);
    const bool score = read % every == 0;
    if (score && !slot) slot = pool_.Acquire();
    if (score && !slot && wait_for_slots) {
      slot_freed_notify_.Wait(kWaitSlice, [this] { return pool_.AvailableApprox(); });
      continue;
    }
    // A frame that will not be scored is dequeued without decoding.
    Status s = score && slot ? source_->Read(pool_[*slot]) : source_->Skip(scratch_);
    const hal::SourceCounters& sc = source_->counters();
    counters_.frames_corrupt.store(sc.corrupt, std::memory_order_relaxed);
    counters_.frames_dropped_by_driver.store(sc.dropped, std::memory_order_relaxed);
    NoteCameraChanges(sc);
    // A file source idles at its end (at_end = "idle"): the learning
    // thread's idle windows count that as parked.
    if (file_source)
      counters_.source_ended.store(s.code() == Code::kUnavailable, std::memory_order_relaxed);
    if (s.code() == Code::kCorrupt || s.code() == Code::kUnavailable) continue;
    if (s.code() == Code::kEndOfStream) break;
    if (!s.ok()) {
      Fail(s);
      break;
    }
    ++read;
    counters_.frames_captured.fetch_add(1, std::memory_order_relaxed);
    if (!score) {
      counters_.frames_skipped_score_every.fetch_add(1, std::memory_order_relaxed);
    } else if (!slot) {
      counters_.frames_skipped_overrun.fetch_add(1, std::memory_order_relaxed);
    } else {
      // Cannot fail: the ring holds as many indices as the pool has slots.
      [[maybe_unused]] bool pushed = to_valuation_.TryPush(*slot);
      slot.reset();
      to_valuation_notify_.Notify();
    }
  }
  // release: pairs with the valuation thread's acquire load; every push above
  // happens before it sees capture_done_.
  capture_done_.store(true, std::memory_order_release);
  to_valuation_notify_.Notify();
}

// The source counts losses and reopens; the journal gets each once.
void Pipeline::NoteCameraChanges(const hal::SourceCounters& sc) {
  if (sc.lost == camera_lost_seen_ && sc.reopened == camera_reopened_seen_) return;
  const auto now = Clock::now();
  if (sc.lost > camera_lost_seen_) {
    camera_lost_seen_ = sc.lost;
    camera_lost_at_ = now;
    counters_.camera_lost.store(sc.lost, std::memory_order_relaxed);
    counters_.camera_available.store(false, std::memory_order_relaxed);
    const std::string why = source_->last_loss();
    LogEvent(kWarning, kMsgCameraLost,
             {{"FRAMESCOPE_CAMERA", source_->name()}, {"FRAMESCOPE_REASON", why}},
             "camera %s lost: %s; reopening with back-off", source_->name().c_str(), why.c_str());
  }
  if (sc.reopened > camera_reopened_seen_) {
    camera_reopened_seen_ = sc.reopened;
    counters_.camera_available.store(true, std::memory_order_relaxed);
    const auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now - camera_lost_at_).count();
    LogEvent(kNotice, kMsgCameraBack,
             {{"FRAMESCOPE_CAMERA", source_->name()}, {"FRAMESCOPE_LOST_MS", std::to_string(ms)}},
             "camera %s back after %lld ms: %s", source_->name().c_str(),
             static_cast<long long>(ms), source_->description().c_str());
  }
}

}  // namespace framescope::daemon
