#include "stage_links.h"

#include <thread>

#include "framescope/journal/log.h"

namespace framescope::pipeline::internal {

using namespace framescope::journal;  // Log, priorities

const char* StageName(Stage stage) {
  switch (stage) {
    case Stage::kCapture:
      return "capture";
    case Stage::kValuation:
      return "valuation";
    case Stage::kSpool:
      return "spool";
  }
  return "?";
}

StageLinks::StageLinks(const config::Config& config_in, cv::Size frame_size, std::size_t pool_slots,
                       std::size_t jpeg_buffers, ipc::Notifier to_valuation_notify_in,
                       ipc::Notifier to_spool_notify_in, ipc::Notifier slot_freed_notify_in)
    : config(config_in),
      pool(pool_slots,
           [frame_size] {
             hal::Frame f;
             f.bgr.create(frame_size, CV_8UC3);
             return f;
           }),
      jpegs(jpeg_buffers),
      to_valuation(ipc::RingCapacityFor(pool_slots)),
      to_valuation_notify(std::move(to_valuation_notify_in)),
      to_spool(ipc::RingCapacityFor(kSpoolQueueFrames)),
      to_spool_notify(std::move(to_spool_notify_in)),
      spool_returns(ipc::RingCapacityFor(jpeg_buffers)),
      slot_freed_notify(std::move(slot_freed_notify_in)) {}

void StageLinks::Beat(Stage stage) {
  const std::int64_t now = NowNs();
  if (static_cast<int>(stage) == hang_stage_ && now >= hang_after_ns_) {
    Log(kWarning, "test fault: the %s thread hangs now ($FRAMESCOPE_TEST_HANG)", StageName(stage));
    while (true) std::this_thread::sleep_for(std::chrono::hours(1));
  }
  beat_ns_[static_cast<int>(stage)].store(now, std::memory_order_relaxed);
}

void StageLinks::ResetBeats() {
  for (auto& b : beat_ns_) b.store(NowNs(), std::memory_order_relaxed);
}

const char* StageLinks::StuckStage(std::chrono::milliseconds deadline) const {
  const std::atomic<bool>* done[kStages] = {&capture_done, &valuation_done, &spool_done};
  const std::int64_t now = NowNs();
  for (int t = 0; t < kStages; ++t) {
    // acquire: pairs with the stage's release store when it ends.
    if (done[t]->load(std::memory_order_acquire)) continue;
    if (now - beat_ns_[t].load(std::memory_order_relaxed) > deadline.count() * 1000000)
      return StageName(static_cast<Stage>(t));
  }
  return "";
}

void StageLinks::SetTestHang(Stage stage, std::chrono::milliseconds after) {
  hang_stage_ = static_cast<int>(stage);
  hang_after_ns_ = NowNs() + after.count() * 1000000;
}

void StageLinks::Fail(Status s) {
  {
    std::lock_guard<std::mutex> lock(error_mu_);
    if (error_.ok()) error_ = s;
  }
  Log(kErr, "%s", s.message().c_str());
  RequestStop();
}

Status StageLinks::error() const {
  std::lock_guard<std::mutex> lock(error_mu_);
  return error_;
}

}  // namespace framescope::pipeline::internal
