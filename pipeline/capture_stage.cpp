#include "capture_stage.h"

#include <optional>

#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"

namespace framescope::pipeline::internal {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs

CaptureStage::CaptureStage(StageLinks& links, std::unique_ptr<hal::Source> source)
    : links_(links), description_(source->description()), source_(std::move(source)) {
  scratch_.bgr.create(source_->frame_size(), CV_8UC3);
}

void CaptureStage::Run() {
  const auto every = static_cast<std::uint64_t>(links_.config.valuation.score_every);
  const bool wait_for_slots = links_.config.camera.pace == config::Pace::kMax;
  const bool file_source = links_.config.camera.source.rfind("v4l2:", 0) != 0;
  std::uint64_t read = 0;
  std::optional<ipc::SlotIndex> slot;  // held across failed reads: only valuation releases slots
  // acquire: pairs with RequestStop's release store (nothing else to see; cheap).
  while (!links_.stop_requested_now()) {
    links_.Beat(Stage::kCapture);
    const bool score = read % every == 0;
    if (score && !slot) slot = links_.pool.Acquire();
    if (score && !slot && wait_for_slots) {
      links_.slot_freed_notify.Wait(kWaitSlice, [this] { return links_.pool.AvailableApprox(); });
      continue;
    }
    // A frame that will not be scored is dequeued without decoding.
    Status s = score && slot ? source_->Read(links_.pool[*slot]) : source_->Skip(scratch_);
    const hal::SourceCounters& sc = source_->counters();
    links_.counters.frames_corrupt.store(sc.corrupt, std::memory_order_relaxed);
    links_.counters.frames_dropped_by_driver.store(sc.dropped, std::memory_order_relaxed);
    NoteCameraChanges(sc);
    // A file source idles at its end (at_end = "idle"): the learning
    // thread's idle windows count that as parked.
    if (file_source)
      links_.counters.source_ended.store(s.code() == Code::kUnavailable, std::memory_order_relaxed);
    if (s.code() == Code::kCorrupt || s.code() == Code::kUnavailable) continue;
    if (s.code() == Code::kEndOfStream) break;
    if (!s.ok()) {
      links_.Fail(s);
      break;
    }
    ++read;
    links_.counters.frames_captured.fetch_add(1, std::memory_order_relaxed);
    if (!score) {
      links_.counters.frames_skipped_score_every.fetch_add(1, std::memory_order_relaxed);
    } else if (!slot) {
      links_.counters.frames_skipped_overrun.fetch_add(1, std::memory_order_relaxed);
    } else {
      // Cannot fail: the ring holds as many indices as the pool has slots.
      [[maybe_unused]] bool pushed = links_.to_valuation.TryPush(*slot);
      slot.reset();
      links_.to_valuation_notify.Notify();
    }
  }
  // release: pairs with the valuation thread's acquire load; every push above
  // happens before it sees capture_done.
  links_.capture_done.store(true, std::memory_order_release);
  links_.to_valuation_notify.Notify();
}

// The source counts losses and reopens; the journal gets each once.
void CaptureStage::NoteCameraChanges(const hal::SourceCounters& sc) {
  if (sc.lost == camera_lost_seen_ && sc.reopened == camera_reopened_seen_) return;
  const auto now = Clock::now();
  if (sc.lost > camera_lost_seen_) {
    camera_lost_seen_ = sc.lost;
    camera_lost_at_ = now;
    links_.counters.camera_lost.store(sc.lost, std::memory_order_relaxed);
    links_.counters.camera_available.store(false, std::memory_order_relaxed);
    const std::string why = source_->last_loss();
    LogEvent(kWarning, kMsgCameraLost,
             {{"FRAMESCOPE_CAMERA", source_->name()}, {"FRAMESCOPE_REASON", why}},
             "camera %s lost: %s; reopening with back-off", source_->name().c_str(), why.c_str());
  }
  if (sc.reopened > camera_reopened_seen_) {
    camera_reopened_seen_ = sc.reopened;
    links_.counters.camera_available.store(true, std::memory_order_relaxed);
    const auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now - camera_lost_at_).count();
    LogEvent(kNotice, kMsgCameraBack,
             {{"FRAMESCOPE_CAMERA", source_->name()}, {"FRAMESCOPE_LOST_MS", std::to_string(ms)}},
             "camera %s back after %lld ms: %s", source_->name().c_str(),
             static_cast<long long>(ms), source_->description().c_str());
  }
}

}  // namespace framescope::pipeline::internal
