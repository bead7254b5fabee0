#include "valuation_stage.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include "framescope/hal/jpeg_encoder.h"
#include "framescope/journal/log.h"
#include "framescope/learning/head_gradient.h"

namespace framescope::pipeline::internal {

using namespace framescope::journal;  // Log, priorities

ValuationStage::ValuationStage(StageLinks& links, valuation::Backbone backbone,
                               valuation::TemporalScorer scorer,
                               std::unique_ptr<valuation::Selector> selector, bool save_reference)
    : links_(links),
      head_gradient_(links.config.valuation.kernel == config::KernelFeature::kHeadGradient),
      kernel_dim_(scorer.dim()),
      held_capacity_(selector->max_held() + 1),
      selection_(links.config.selection),
      backbone_(std::move(backbone)),
      scorer_(std::move(scorer)),
      selector_(std::move(selector)),
      reference_saved_(!save_reference),
      cadence_(links.config.learning.detect_every) {
  for (std::uint32_t i = 0; i < links_.jpegs.size(); ++i) free_jpegs_.push_back(i);
  pending_slots_.resize(links_.pool.size());
  slot_detections_.resize(links_.pool.size());
  held_.resize(held_capacity_);
  scores_.reserve(scorer_.max_final_per_call());
  decisions_.reserve(selector_->max_decisions_per_call() * (scorer_.max_final_per_call() + 1));
  feature_.resize(backbone_.dim());
  feature64_.resize(scorer_.dim());
  if (save_reference && scorer_.reference().rolling())
    first_rows_.reserve(static_cast<std::size_t>(links.config.valuation.mmd.reservoir) *
                        backbone_.dim());
}

ValuationStage::~ValuationStage() {
  delete next_selector_.exchange(nullptr, std::memory_order_acquire);
}

Status ValuationStage::SwapSelection(const config::SelectionConfig& selection) {
  FS_ASSIGN_OR_RETURN(auto next, valuation::MakeSelector(selection, kernel_dim_));
  if ((next)->max_held() + 1 > held_capacity_)
    return InvalidArgument("the new policy may hold " + std::to_string((next)->max_held()) +
                           " frames, more than the " + std::to_string(held_capacity_ - 1) +
                           " the buffers were sized for at start: needs a restart");
  // release: pairs with the valuation thread's acquire exchange.
  valuation::Selector* previous =
      next_selector_.exchange(next.release(), std::memory_order_acq_rel);
  delete previous;  // a swap the valuation thread never took
  std::lock_guard lock(selection_mu_);
  selection_ = selection;
  return Status::Ok();
}

config::SelectionConfig ValuationStage::selection() const {
  std::lock_guard lock(selection_mu_);
  return selection_;
}

bool ValuationStage::SelectionPaused() const {
  return links_.counters.selection_paused.load(std::memory_order_relaxed) ||
         operator_paused_.load(std::memory_order_relaxed);
}

Status ValuationStage::FlushSelector() {
  decisions_.clear();
  selector_->Flush(decisions_);
  for (const auto& d : decisions_) FS_RETURN_IF_ERROR(DecideHeld(d));
  return Status::Ok();
}

void ValuationStage::Run() {
  Status s;
  while (s.ok()) {
    links_.Beat(Stage::kValuation);
    while (auto back = links_.spool_returns.TryPop()) free_jpegs_.push_back(*back);
    // A stop (not the end of a file): the frames still queued are let go
    // instead of each going through the backbone, so stopping takes at most
    // the frame in hand, however slow the backbone (an emulated CPU took
    // 17 s a frame). Nothing accepted is lost: a frame counts once stored,
    // and the frames already valued are still finalised below.
    // acquire: pairs with RequestStop's release store.
    if (links_.stop_requested_now()) {
      // Until the capture thread has finished: a frame it pushes between
      // this thread's drain and its own look at the stop flag is let go
      // and counted too, so every captured frame is accounted for (scored,
      // skipped or unvalued at stop).
      for (;;) {
        // acquire: pairs with the capture thread's release store of
        // capture_done; every push happens before it, so a drain after
        // seeing it true finds the last of them.
        const bool capture_done = links_.capture_done.load(std::memory_order_acquire);
        while (auto slot = links_.to_valuation.TryPop()) {
          links_.pool.Release(*slot);
          links_.counters.frames_unvalued_at_stop.fetch_add(1, std::memory_order_relaxed);
        }
        links_.slot_freed_notify.Notify();
        if (capture_done) break;
        links_.Beat(Stage::kValuation);
        links_.to_valuation_notify.Wait(kWaitSlice, [this] {
          return !links_.to_valuation.EmptyApprox() ||
                 links_.capture_done.load(std::memory_order_acquire);
        });
      }
      break;
    }
    if (auto slot = links_.to_valuation.TryPop()) {
      s = ValueFrame(*slot);
      continue;
    }
    // acquire: pairs with the capture thread's release store of capture_done.
    if (links_.capture_done.load(std::memory_order_acquire)) {
      if (auto slot = links_.to_valuation.TryPop()) {  // pushed just before it finished
        s = ValueFrame(*slot);
        continue;
      }
      break;
    }
    links_.to_valuation_notify.Wait(kWaitSlice, [this] {
      return !links_.to_valuation.EmptyApprox() ||
             links_.capture_done.load(std::memory_order_acquire);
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
    if (s.ok()) s = FlushSelector();
  }
  PublishStatistics();  // what the next start begins with
  if (!s.ok()) links_.Fail(s);
  // release: pairs with the spool thread's acquire load of valuation_done.
  links_.valuation_done.store(true, std::memory_order_release);
  links_.to_spool_notify.Notify();
}

Status ValuationStage::ValueFrame(ipc::SlotIndex slot) {
  hal::Frame& frame = links_.pool[slot];
  // A gap longer than camera.gap_timeout_ms ends the segment: windows never span it.
  if (have_last_frame_ && frame.segment == last_segment_ &&
      frame.captured_mono - last_frame_mono_ >
          std::chrono::milliseconds(links_.config.camera.gap_timeout_ms) &&
      // at "max" the clock between frames measures this machine, not the scene
      links_.config.camera.pace != config::Pace::kMax)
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
  if (++valued_since_statistics_ >= kStatisticsEveryFrames) PublishStatistics();

  if (!reference_saved_ && scorer_.reference().rolling()) CollectFirstRows();
  const bool rows_ready =
      scorer_.reference().rolling()
          ? first_rows_.capacity() > 0 && first_rows_.size() == first_rows_.capacity()
          : scorer_.reference().ready() && !scorer_.reference().reservoir_rows().empty();
  if (!reference_saved_ && rows_ready) {
    // Once: the spool thread owns the store and saves it.
    links_.reference_rows =
        scorer_.reference().rolling() ? first_rows_ : scorer_.reference().reservoir_rows();
    reference_saved_ = true;
    // release: publishes reference_rows to the spool thread's acquire exchange.
    links_.reference_ready.store(true, std::memory_order_release);
  }
  return Status::Ok();
}

void ValuationStage::PublishStatistics() {
  valued_since_statistics_ = 0;
  if (!scorer_.CopyStatistics(statistics_) || statistics_.frames == 0) return;
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  std::lock_guard<std::mutex> lock(links_.statistics_mu);
  links_.statistics.frames = statistics_.frames;
  links_.statistics.mean.assign(statistics_.mean.begin(), statistics_.mean.end());
  links_.statistics.var.assign(statistics_.var.begin(), statistics_.var.end());
  links_.statistics.saved_at_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now).count();
  links_.statistics_fresh = true;
}

void ValuationStage::CollectFirstRows() {
  if (first_rows_.size() + feature64_.size() > first_rows_.capacity()) return;
  double sq = 0;
  for (double v : feature64_) sq += v * v;
  const double norm = std::sqrt(sq);
  if (!std::isfinite(norm) || norm < 1e-12) return;             // a degenerate frame
  for (double v : feature64_) first_rows_.push_back(v / norm);  // within the reservation
}

// The head reads the map the backbone just made: one forward pass serves
// the valuation and the detector.
void ValuationStage::Detect(ipc::SlotIndex slot, const DetectorModel* model) {
  const hal::Frame& frame = links_.pool[slot];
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
  options.score_threshold = static_cast<float>(links_.config.learning.score_threshold);
  const learning::FeatureMapView view{map.ptr<float>(), map.size[1], map.size[2], map.size[3]};
  const bool gradient_fits = learning::HeadGradientDim(model->head) == feature64_.size();
  if (head_gradient_ && map.size[1] == model->head.channels() && !gradient_fits &&
      model->version != unusable_detector_version_) {
    Log(kWarning,
        "valuation.kernel = \"head-gradient\": detector v%lld has %zu gradient values where "
        "the scorer was made for %zu; frames are not valued until a head of that shape is "
        "active (restart to take this one's)",
        static_cast<long long>(model->version), learning::HeadGradientDim(model->head),
        feature64_.size());
    unusable_detector_version_ = model->version;
  }
  auto boxes = learning::DetectWithGradient(
      model->head, view, frame.bgr.cols, frame.bgr.rows, options, detect_scratch_,
      head_gradient_ && gradient_fits ? std::span<double>(feature64_) : std::span<double>());
  if (!counts) return;
  const learning::FrameObjects seen =
      cadence_.Detected(std::move(boxes), frame.segment + segment_bump_);
  slot_detections_[slot] = seen;
  links_.counters.frames_detected.fetch_add(1, std::memory_order_relaxed);
  links_.counters.objects_detected.fetch_add(static_cast<std::uint64_t>(seen.objects),
                                             std::memory_order_relaxed);
  links_.counters.detector_model_version.store(static_cast<std::uint64_t>(model->version),
                                               std::memory_order_relaxed);
}

store::FrameRecord ValuationStage::RecordOf(const valuation::FrameScore& s,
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
Status ValuationStage::Deliver(const valuation::FrameScore& score) {
  if (pending_count_ == 0) return Internal("valuation: a score without a pending frame");
  const ipc::SlotIndex slot = pending_slots_[pending_head_];
  pending_head_ = (pending_head_ + 1) % pending_slots_.size();
  --pending_count_;
  const hal::Frame& frame = links_.pool[slot];
  const auto latency = static_cast<std::uint64_t>((Clock::now() - frame.captured_mono).count());
  links_.counters.frames_scored.fetch_add(1, std::memory_order_relaxed);
  links_.counters.capture_to_score_ns_sum.fetch_add(latency, std::memory_order_relaxed);
  StoreMax(links_.counters.capture_to_score_ns_max, latency);
  links_.counters.capture_to_score.Observe(latency);
  if (score.degenerate) links_.counters.frames_degenerate.fetch_add(1, std::memory_order_relaxed);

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
    FS_RETURN_IF_ERROR(FlushSelector());  // the old policy decides what it holds
    selector_.reset(next);                // only the valuation thread takes it: never null here
    scorer_.RestartBlock();               // kappa's blocks are the new selector's
  }
  if (select_next_.load(std::memory_order_relaxed) && !score.degenerate) {
    // The operator's "select now": this frame goes to the spool; the
    // selector never sees it (its protocol wants a decision per offer). The
    // scorer counted it, so kappa's blocks run one frame ahead of the
    // selector's until the next swap: each later selector block has one
    // frame valued with the next block's kappa (docs/valuation-notes.md).
    select_next_.store(false, std::memory_order_relaxed);
    Status forced = DecideOffered({score.seq, true}, score, slot);
    links_.pool.Release(slot);
    links_.slot_freed_notify.Notify();
    return forced;
  }
  const bool paused = SelectionPaused();
  valuation::Candidate c{score.seq, score.value, score.stream_time,
                         frame.jpeg.empty() ? jpeg_bytes_estimate_ : frame.jpeg.size(),
                         !score.degenerate && !paused};
  c.settled = score.settled;
  c.objects = slot_detections_[slot].objects;
  c.object_changes = slot_detections_[slot].changes;
  c.feature = score.kernel_feature;
  decisions_.clear();
  selector_->Offer(c, decisions_);
  bool decided = false;
  Status s;
  for (const auto& d : decisions_) {
    const bool offered = d.seq == score.seq;
    decided = decided || offered;
    s = offered ? DecideOffered(d, score, slot) : DecideHeld(d);
    if (!s.ok()) break;
  }
  if (s.ok() && !decided) {
    // Held by the selector: keep its JPEG, give back the frame's slot.
    FS_ASSIGN_OR_RETURN(auto buffer, TakeBuffer());
    FS_RETURN_IF_ERROR(Encode(frame, links_.jpegs[buffer]));
    auto free_held =
        std::find_if(held_.begin(), held_.end(), [](const Held& h) { return !h.used; });
    if (free_held == held_.end())
      return Internal("valuation: the selector holds more frames than it said");
    *free_held =
        Held{score.seq, buffer, RecordOf(score, frame), SteadyNs(frame.captured_mono), true};
  }
  links_.pool.Release(slot);
  links_.slot_freed_notify.Notify();
  return s;
}

Status ValuationStage::DecideOffered(const valuation::Decision& d,
                                     const valuation::FrameScore& score, ipc::SlotIndex slot) {
  if (!d.selected) return Status::Ok();
  const hal::Frame& frame = links_.pool[slot];
  FS_ASSIGN_OR_RETURN(auto buffer, TakeBuffer());
  FS_RETURN_IF_ERROR(Encode(frame, links_.jpegs[buffer]));
  return SendToSpool(buffer, RecordOf(score, frame), SteadyNs(frame.captured_mono));
}

Status ValuationStage::DecideHeld(const valuation::Decision& d) {
  auto h = std::find_if(held_.begin(), held_.end(),
                        [&](const Held& x) { return x.used && x.seq == d.seq; });
  if (h == held_.end()) return Internal("valuation: a decision for a frame nobody holds");
  h->used = false;
  if (!d.selected || SelectionPaused()) {
    free_jpegs_.push_back(h->buffer);
    return Status::Ok();
  }
  return SendToSpool(h->buffer, h->record, h->captured_ns);
}

Result<std::uint32_t> ValuationStage::TakeBuffer() {
  // Only when the spool is behind by every buffer: wait for it (the
  // capture thread keeps reading and counts overruns meanwhile).
  while (free_jpegs_.empty()) {
    if (auto back = links_.spool_returns.TryPop()) {
      free_jpegs_.push_back(*back);
      break;
    }
    if (links_.spool_done.load(std::memory_order_acquire))
      return Internal("spool thread ended early");
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::uint32_t b = free_jpegs_.back();
  free_jpegs_.pop_back();
  return b;
}

Status ValuationStage::Encode(const hal::Frame& frame, std::vector<std::uint8_t>& out) {
  FS_RETURN_IF_ERROR(
      hal::EncodeFrame(frame, static_cast<int>(links_.config.store.jpeg_quality), out));
  if (frame.jpeg.empty()) jpeg_bytes_estimate_ = out.size();
  return Status::Ok();
}

Status ValuationStage::SendToSpool(std::uint32_t buffer, const store::FrameRecord& record,
                                   std::int64_t captured_ns) {
  SpoolItem item{buffer, static_cast<std::uint32_t>(links_.jpegs[buffer].size()), record, NowNs(),
                 captured_ns};
  while (!links_.to_spool.TryPush(item)) {
    if (links_.spool_done.load(std::memory_order_acquire))
      return Internal("spool thread ended early");
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  links_.to_spool_notify.Notify();
  return Status::Ok();
}

}  // namespace framescope::pipeline::internal
