// The pipeline's valuation thread (pipeline.h): each frame through the
// backbone, the on-vehicle head when due, the temporal scorer and the
// selector; a selected frame's JPEG to the spool thread, a held one's kept
// until its block decides.
#include <algorithm>
#include <cmath>

#include "framescope/hal/jpeg_encoder.h"
#include "framescope/learning/head_gradient.h"
#include "log.h"
#include "pipeline.h"
#include "pipeline_internal.h"

namespace framescope::daemon {

using pipeline_internal::Clock;
using pipeline_internal::kWaitSlice;
using pipeline_internal::NowNs;
using pipeline_internal::SteadyNs;
using pipeline_internal::StoreMax;

void Pipeline::ValuationLoop() {
  Status s;
  while (s.ok()) {
    Beat(kValuation);
    while (auto back = spool_returns_.TryPop()) free_jpegs_.push_back(*back);
    // A stop (not the end of a file): the frames still queued are let go
    // instead of each going through the backbone, so stopping takes at most
    // the frame in hand, however slow the backbone (an emulated CPU took
    // 17 s a frame). Nothing accepted is lost: a frame counts once stored,
    // and the frames already valued are still finalised below.
    // acquire: pairs with RequestStop's release store.
    if (stop_requested_.load(std::memory_order_acquire)) {
      // Until the capture thread has finished: a frame it pushes between
      // this thread's drain and its own look at the stop flag is let go
      // and counted too, so every captured frame is accounted for (scored,
      // skipped or unvalued at stop).
      for (;;) {
        // acquire: pairs with the capture thread's release store of
        // capture_done_; every push happens before it, so a drain after
        // seeing it true finds the last of them.
        const bool capture_done = capture_done_.load(std::memory_order_acquire);
        while (auto slot = to_valuation_.TryPop()) {
          pool_.Release(*slot);
          counters_.frames_unvalued_at_stop.fetch_add(1, std::memory_order_relaxed);
        }
        slot_freed_notify_.Notify();
        if (capture_done) break;
        Beat(kValuation);
        to_valuation_notify_.Wait(kWaitSlice, [this] {
          return !to_valuation_.EmptyApprox() || capture_done_.load(std::memory_order_acquire);
        });
      }
      break;
    }
    if (auto slot = to_valuation_.TryPop()) {
      s = ValueFrame(*slot);
      continue;
    }
    // acquire: pairs with the capture thread's release store of capture_done_.
    if (capture_done_.load(std::memory_order_acquire)) {
      if (auto slot = to_valuation_.TryPop()) {  // pushed just before it finished
        s = ValueFrame(*slot);
        continue;
      }
      break;
    }
    to_valuation_notify_.Wait(kWaitSlice, [this] {
      return !to_valuation_.EmptyApprox() || capture_done_.load(std::memory_order_acquire);
    });
  }
  if (s.ok()) {
    // End of stream or stop: every pending frame becomes final, and the
    // selector decides what it still holds.
    scores_.clear();
    scorer_.EndSegment(scores_);
    for (const auto& score : scores_) {
      s = Deliver(score);
      if (!s.ok()) break;
    }
    if (s.ok()) {
      decisions_.clear();
      selector_->Flush(decisions_);
      for (const auto& d : decisions_) {
        s = Decide(d, nullptr, 0);
        if (!s.ok()) break;
      }
    }
  }
  if (!s.ok()) Fail(s);
  // release: pairs with the spool thread's acquire load of valuation_done_.
  valuation_done_.store(true, std::memory_order_release);
  to_spool_notify_.Notify();
}

Status Pipeline::ValueFrame(ipc::SlotIndex slot) {
  hal::Frame& frame = pool_[slot];
  // A gap longer than camera.gap_timeout_ms ends the segment: windows never span it.
  if (have_last_frame_ && frame.segment == last_segment_ &&
      frame.captured_mono - last_frame_mono_ >
          std::chrono::milliseconds(config_.camera.gap_timeout_ms) &&
      // at "max" the clock between frames measures this machine, not the scene
      config_.camera.pace != config::Pace::kMax)
    ++segment_bump_;
  have_last_frame_ = true;
  last_frame_mono_ = frame.captured_mono;
  last_segment_ = frame.segment;

  // The head runs on this frame when a model is active and its turn has
  // come (learning.detect_every); only then does the pass compute the
  // head's map, if that is another output than the pooled one.
  // acquire: pairs with SetDetector's release store.
  std::shared_ptr<const DetectorModel> model = detector_.load(std::memory_order_acquire);
  if (model && model->head.backbone().output != backbone_.map_output()) {
    if (Status m = backbone_.SetMapOutput(model->head.backbone().output); !m.ok()) {
      // The learner checked the head against this backbone's model: a
      // failure here is a model file changed underneath; run without it
      // (and say so once per version).
      if (model->version != unusable_detector_version_)
        Log(kWarning, "detector v%lld not used: %s", static_cast<long long>(model->version),
            m.message().c_str());
      unusable_detector_version_ = model->version;
      model.reset();
    }
  }
  // The head-gradient kernel needs the head on every frame.
  const bool run_head = model && (cadence_.due() || head_gradient_);
  FS_RETURN_IF_ERROR(backbone_.Extract(frame.bgr, feature_, run_head));
  Detect(slot, run_head ? model.get() : nullptr);
  if (!head_gradient_)
    for (std::size_t k = 0; k < feature_.size(); ++k) feature64_[k] = feature_[k];
  pending_slots_[(pending_head_ + pending_count_) % pending_slots_.size()] = slot;
  ++pending_count_;
  scores_.clear();
  FS_RETURN_IF_ERROR(scorer_.Push(frame.seq, frame.segment + segment_bump_, frame.stream_time,
                                  feature64_, scores_));
  for (const auto& score : scores_) FS_RETURN_IF_ERROR(Deliver(score));

  if (!reference_saved_ && scorer_.reference().rolling()) CollectFirstRows();
  const bool rows_ready =
      scorer_.reference().rolling()
          ? first_rows_.capacity() > 0 && first_rows_.size() == first_rows_.capacity()
          : scorer_.reference().ready() && !scorer_.reference().reservoir_rows().empty();
  if (!reference_saved_ && rows_ready) {
    // Once: the spool thread owns the store and saves it.
    reference_rows_ =
        scorer_.reference().rolling() ? first_rows_ : scorer_.reference().reservoir_rows();
    reference_saved_ = true;
    // release: publishes reference_rows_ to the spool thread's acquire exchange.
    reference_ready_.store(true, std::memory_order_release);
  }
  return Status::Ok();
}

void Pipeline::CollectFirstRows() {
  if (first_rows_.size() + feature64_.size() > first_rows_.capacity()) return;
  double sq = 0;
  for (double v : feature64_) sq += v * v;
  const double norm = std::sqrt(sq);
  if (!std::isfinite(norm) || norm < 1e-12) return;             // a degenerate frame
  for (double v : feature64_) first_rows_.push_back(v / norm);  // within the reservation
}

// The head reads the map the backbone just made: one forward pass serves
// the valuation and the detector.
void Pipeline::Detect(ipc::SlotIndex slot, const DetectorModel* model) {
  const hal::Frame& frame = pool_[slot];
  slot_detections_[slot] = cadence_.Skipped();
  const bool counts = cadence_.due();  // the event and density policies' turn
  if (!counts) cadence_.CountDown();
  // With the head-gradient kernel the head runs on every frame; a frame
  // without a usable head gets a zero feature, which the scorer reports as
  // degenerate and never selects.
  if (head_gradient_) std::fill(feature64_.begin(), feature64_.end(), 0.0);
  if (!counts && !head_gradient_) return;
  const cv::Mat& map = backbone_.feature_map();
  if (!model || map.dims != 4) return;
  learning::DecodeOptions options;
  options.score_threshold = static_cast<float>(config_.learning.score_threshold);
  const learning::FeatureMapView view{map.ptr<float>(), map.size[1], map.size[2], map.size[3]};
  auto boxes = model->head.Detect(view, frame.bgr.cols, frame.bgr.rows, options, detect_scratch_);
  if (head_gradient_ && map.size[1] == model->head.channels()) {
    if (learning::HeadGradientDim(model->head) == feature64_.size()) {
      learning::HeadGradient(model->head, view, boxes, frame.bgr.cols, frame.bgr.rows,
                             detect_scratch_, feature64_);
    } else if (model->version != unusable_detector_version_) {
      Log(kWarning,
          "valuation.kernel = \"head-gradient\": detector v%lld has %zu gradient values where "
          "the scorer was made for %zu; frames are not valued until a head of that shape is "
          "active (restart to take this one's)",
          static_cast<long long>(model->version), learning::HeadGradientDim(model->head),
          feature64_.size());
      unusable_detector_version_ = model->version;
    }
  }
  if (!counts) return;
  const learning::FrameObjects seen =
      cadence_.Detected(std::move(boxes), frame.segment + segment_bump_);
  slot_detections_[slot] = seen;
  counters_.frames_detected.fetch_add(1, std::memory_order_relaxed);
  counters_.objects_detected.fetch_add(static_cast<std::uint64_t>(seen.objects),
                                       std::memory_order_relaxed);
  counters_.detector_model_version.store(static_cast<std::uint64_t>(model->version),
                                         std::memory_order_relaxed);
}

store::FrameRecord Pipeline::RecordOf(const valuation::FrameScore& s,
                                      const hal::Frame& frame) const {
  store::FrameRecord r;
  r.segment = s.segment;
  r.seq = s.seq;
  r.captured_at_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(frame.captured_wall.time_since_epoch())
          .count();
  r.value = s.value;
  r.tntk = s.tntk;
  r.mmd = s.mmd;
  r.dynamics = s.dynamics;
  r.w_s = s.w_s;
  return r;
}

// A score became final: its frame is the oldest pending slot.
Status Pipeline::Deliver(const valuation::FrameScore& score) {
  if (pending_count_ == 0) return Internal("valuation: a score without a pending frame");
  const ipc::SlotIndex slot = pending_slots_[pending_head_];
  pending_head_ = (pending_head_ + 1) % pending_slots_.size();
  --pending_count_;
  const hal::Frame& frame = pool_[slot];
  const auto latency = static_cast<std::uint64_t>((Clock::now() - frame.captured_mono).count());
  counters_.frames_scored.fetch_add(1, std::memory_order_relaxed);
  counters_.capture_to_score_ns_sum.fetch_add(latency, std::memory_order_relaxed);
  StoreMax(counters_.capture_to_score_ns_max, latency);
  counters_.capture_to_score.Observe(latency);
  if (score.degenerate) counters_.frames_degenerate.fetch_add(1, std::memory_order_relaxed);

  if (uplink_extra_) {
    // Relaxed: a monotonic statistic; nothing else is read through it.
    const std::uint64_t extra = uplink_extra_->load(std::memory_order_relaxed);
    if (extra > uplink_extra_seen_) {
      selector_->ChargeUplinkBytes(extra - uplink_extra_seen_);
      uplink_extra_seen_ = extra;
    }
  }
  // A plain load first: the exchange (a read-modify-write) runs only when a
  // swap is waiting, not on every frame. acquire on the exchange pairs with
  // SwapSelection's release exchange (the new selector is built).
  if (next_selector_.load(std::memory_order_relaxed) != nullptr) {
    valuation::Selector* next = next_selector_.exchange(nullptr, std::memory_order_acquire);
    decisions_.clear();
    selector_->Flush(decisions_);  // the old policy decides what it holds
    for (const auto& d : decisions_) FS_RETURN_IF_ERROR(Decide(d, nullptr, 0));
    selector_.reset(next);   // only the valuation thread takes it: never null here
    scorer_.RestartBlock();  // kappa's blocks are the new selector's
  }
  if (select_next_.load(std::memory_order_relaxed) && !score.degenerate) {
    // The operator's "select now": this frame goes to the spool; the
    // selector never sees it (its protocol wants a decision per offer). The
    // scorer counted it, so kappa's blocks run one frame ahead of the
    // selector's until the next swap: each later selector block has one
    // frame valued with the next block's kappa (docs/valuation-notes.md).
    select_next_.store(false, std::memory_order_relaxed);
    Status forced = Decide({score.seq, true}, &score, slot);
    pool_.Release(slot);
    slot_freed_notify_.Notify();
    return forced;
  }
  const bool paused = counters_.selection_paused.load(std::memory_order_relaxed) ||
                      operator_paused_.load(std::memory_order_relaxed);
  valuation::Candidate c{score.seq, score.value, score.stream_time,
                         frame.jpeg.empty() ? jpeg_bytes_estimate_ : frame.jpeg.size(),
                         !score.degenerate && !paused};
  c.objects = slot_detections_[slot].objects;
  c.object_changes = slot_detections_[slot].changes;
  c.feature = score.kernel_feature;
  decisions_.clear();
  selector_->Offer(c, decisions_);
  bool decided = false;
  Status s;
  for (const auto& d : decisions_) {
    if (d.seq == score.seq) decided = true;
    s = Decide(d, &score, slot);
    if (!s.ok()) break;
  }
  if (s.ok() && !decided) {
    // Held by the selector: keep its JPEG, give back the frame's slot.
    FS_ASSIGN_OR_RETURN(auto buffer, TakeBuffer());
    FS_RETURN_IF_ERROR(Encode(frame, jpegs_[buffer]));
    auto free_held =
        std::find_if(held_.begin(), held_.end(), [](const Held& h) { return !h.used; });
    if (free_held == held_.end())
      return Internal("valuation: the selector holds more frames than it said");
    *free_held =
        Held{score.seq, buffer, RecordOf(score, frame), SteadyNs(frame.captured_mono), true};
  }
  pool_.Release(slot);
  slot_freed_notify_.Notify();
  return s;
}

// `score`/`slot` describe the frame just offered; other decisions concern held frames.
Status Pipeline::Decide(const valuation::Decision& d, const valuation::FrameScore* score,
                        ipc::SlotIndex slot) {
  if (score && d.seq == score->seq) {
    if (!d.selected) return Status::Ok();
    FS_ASSIGN_OR_RETURN(auto buffer, TakeBuffer());
    FS_RETURN_IF_ERROR(Encode(pool_[slot], jpegs_[buffer]));
    return SendToSpool(buffer, RecordOf(*score, pool_[slot]), SteadyNs(pool_[slot].captured_mono));
  }
  auto h = std::find_if(held_.begin(), held_.end(),
                        [&](const Held& x) { return x.used && x.seq == d.seq; });
  if (h == held_.end()) return Internal("valuation: a decision for a frame nobody holds");
  h->used = false;
  if (!d.selected || counters_.selection_paused.load(std::memory_order_relaxed) ||
      operator_paused_.load(std::memory_order_relaxed)) {
    free_jpegs_.push_back(h->buffer);
    return Status::Ok();
  }
  return SendToSpool(h->buffer, h->record, h->captured_ns);
}

Result<std::uint32_t> Pipeline::TakeBuffer() {
  // Only when the spool is behind by every buffer: wait for it (the
  // capture thread keeps reading and counts overruns meanwhile).
  while (free_jpegs_.empty()) {
    if (auto back = spool_returns_.TryPop()) {
      free_jpegs_.push_back(*back);
      break;
    }
    if (spool_done_.load(std::memory_order_acquire)) return Internal("spool thread ended early");
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::uint32_t b = free_jpegs_.back();
  free_jpegs_.pop_back();
  return b;
}

Status Pipeline::Encode(const hal::Frame& frame, std::vector<std::uint8_t>& out) {
  FS_RETURN_IF_ERROR(hal::EncodeFrame(frame, static_cast<int>(config_.store.jpeg_quality), out));
  if (frame.jpeg.empty()) jpeg_bytes_estimate_ = out.size();
  return Status::Ok();
}

Status Pipeline::SendToSpool(std::uint32_t buffer, const store::FrameRecord& record,
                             std::int64_t captured_ns) {
  SpoolItem item{buffer, static_cast<std::uint32_t>(jpegs_[buffer].size()), record, NowNs(),
                 captured_ns};
  while (!to_spool_.TryPush(item)) {
    if (spool_done_.load(std::memory_order_acquire)) return Internal("spool thread ended early");
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  to_spool_notify_.Notify();
  return Status::Ok();
}

}  // namespace framescope::daemon
