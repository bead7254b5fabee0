#include "pipeline.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "framescope/learning/head_gradient.h"
#include "framescope/valuation/reference_loader.h"
#include "log.h"
#include "message_ids.h"

namespace framescope::daemon {
namespace {

using Clock = std::chrono::steady_clock;

std::int64_t SteadyNs(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

std::int64_t NowNs() {
  return SteadyNs(Clock::now());
}

void StoreMax(std::atomic<std::uint64_t>& a, std::uint64_t v) {
  std::uint64_t cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

// Free space selection wants beyond the refused frame before it resumes
// on a disk that was full: the row, the WAL's growth, the next frames.
constexpr std::int64_t kResumeMarginBytes = 1 << 20;
constexpr auto kWaitSlice = std::chrono::milliseconds(100);

}  // namespace

Result<std::unique_ptr<Pipeline>> Pipeline::Create(const config::Config& config,
                                                   const std::string& models_dir) {
  // The store first: it is quick, and its errors (another daemon holds it,
  // the sandbox keeps it read-only) are the likeliest misconfiguration,
  // which must not wait behind the camera and the model loads (over a
  // minute on the VM test's emulated CPU).
  auto store = store::Store::Open(config.store);
  if (!store.ok()) return store.status();
  hal::SourceOptions source_options;
  source_options.min_decode_size =
      cv::Size(static_cast<int>(config.valuation.backbone.input_width),
               static_cast<int>(config.valuation.backbone.input_height));
  auto source = hal::OpenSource(config.camera, source_options);
  if (!source.ok()) return source.status();
  auto backbone = valuation::Backbone::Load(config.valuation.backbone, models_dir);
  if (!backbone.ok()) return backbone.status();
  // The kernel's feature: the pooled one, or the head's gradient, whose
  // width is the initial head's (every version after it is trained from it).
  const bool head_gradient = config.valuation.kernel == "head-gradient";
  std::size_t kernel_dim = backbone->dim();
  if (head_gradient) {
    auto head = ReadInitialHead(config.learning, models_dir);
    if (!head.ok())
      return InvalidArgument("valuation.kernel = \"head-gradient\": " + head.status().message());
    kernel_dim = learning::HeadGradientDim(*head);
  }
  std::vector<double> saved;
  FS_RETURN_IF_ERROR((*store)->LoadReference(backbone->dim(), saved));
  if (head_gradient) saved.clear();  // unit features of the pooled kernel: not this space
  auto reference = valuation::LoadReference(config.valuation.mmd, "", kernel_dim, saved);
  if (!reference.ok()) return reference.status();
  auto scorer = valuation::TemporalScorer::Create(
      config.valuation, kernel_dim, std::move(reference).value(), config.selection.block_frames);
  if (!scorer.ok()) return scorer.status();
  auto selector = valuation::MakeSelector(config.selection, kernel_dim);
  if (!selector.ok()) return selector.status();
  auto n1 = ipc::Notifier::Create();
  auto n2 = ipc::Notifier::Create();
  auto n3 = ipc::Notifier::Create();
  if (!n1.ok()) return n1.status();
  if (!n2.ok()) return n2.status();
  if (!n3.ok()) return n3.status();
  std::unique_ptr<Pipeline> p(
      new Pipeline(config, std::move(source).value(), std::move(backbone).value(),
                   std::move(scorer).value(), std::move(selector).value(), std::move(store).value(),
                   std::move(n1).value(), std::move(n2).value(), std::move(n3).value()));
  // The saved first frames are pooled unit features, for `profile build`: a
  // head-gradient daemon has none to give.
  p->reference_saved_ = !saved.empty() || !config.valuation.mmd.profile.empty() || head_gradient;
  if (!p->reference_saved_ && p->scorer_.reference().rolling())
    p->first_rows_.reserve(static_cast<std::size_t>(config.valuation.mmd.reservoir) *
                           p->backbone_.dim());
  return p;
}

namespace {
// Slots: the configured queue plus the frames valuation holds until their
// scores are final (at most w + 1, plus a spare).
std::size_t PoolSlots(const config::Config& c) {
  return static_cast<std::size_t>(c.camera.ring_frames + c.valuation.window + 2);
}
}  // namespace

Pipeline::Pipeline(const config::Config& config, std::unique_ptr<hal::Source> source,
                   valuation::Backbone backbone, valuation::TemporalScorer scorer,
                   std::unique_ptr<valuation::Selector> selector,
                   std::unique_ptr<store::Store> store, ipc::Notifier to_valuation_notify,
                   ipc::Notifier to_spool_notify, ipc::Notifier slot_freed_notify)
    : config_(config),
      source_(std::move(source)),
      backbone_(std::move(backbone)),
      scorer_(std::move(scorer)),
      selector_(std::move(selector)),
      store_(std::move(store)),
      pool_(PoolSlots(config),
            [size = source_->frame_size()] {
              hal::Frame f;
              f.bgr.create(size, CV_8UC3);
              return f;
            }),
      slot_freed_notify_(std::move(slot_freed_notify)),
      to_valuation_(ipc::RingCapacityFor(PoolSlots(config))),
      to_valuation_notify_(std::move(to_valuation_notify)),
      to_spool_(ipc::RingCapacityFor(16)),
      to_spool_notify_(std::move(to_spool_notify)),
      spool_returns_(ipc::RingCapacityFor(selector_->max_held() + 16 + 2)),
      retention_({config.store, config.learning}, config.store.dir) {
  scratch_.bgr.create(source_->frame_size(), CV_8UC3);
  camera_description_ = source_->description();
  // JPEG buffers: one per frame the selector may hold, one per spool slot,
  // and two for the frame being encoded.
  const std::size_t buffers = selector_->max_held() + 16 + 2;
  jpegs_.resize(buffers);
  for (std::uint32_t i = 0; i < buffers; ++i) free_jpegs_.push_back(i);
  pending_slots_.resize(pool_.size());
  slot_detections_.resize(pool_.size());
  held_.resize(selector_->max_held() + 1);
  held_capacity_ = held_.size();
  selection_ = config.selection;
  scores_.reserve(scorer_.max_final_per_call());
  decisions_.reserve(selector_->max_decisions_per_call() * (scorer_.max_final_per_call() + 1));
  feature_.resize(backbone_.dim());
  head_gradient_ = config.valuation.kernel == "head-gradient";
  feature64_.resize(scorer_.dim());
}

Pipeline::~Pipeline() {
  RequestStop();
  Join();
  delete next_selector_.exchange(nullptr, std::memory_order_acquire);
}

void Pipeline::Beat(ThreadId t) {
  const std::int64_t now = NowNs();
  if (t == hang_thread_ && now >= hang_after_ns_) {
    Log(kWarning, "test fault: the %s thread hangs now ($FRAMESCOPE_TEST_HANG)",
        t == kCapture     ? "capture"
        : t == kValuation ? "valuation"
                          : "spool");
    while (true) std::this_thread::sleep_for(std::chrono::hours(1));
  }
  beat_ns_[t].store(now, std::memory_order_relaxed);
}

std::string Pipeline::StuckThread(std::chrono::milliseconds deadline) const {
  static constexpr const char* kNames[kThreads] = {"capture", "valuation", "spool"};
  const std::atomic<bool>* done[kThreads] = {&capture_done_, &valuation_done_, &spool_done_};
  const std::int64_t now = NowNs();
  for (int t = 0; t < kThreads; ++t) {
    // acquire: pairs with the thread's release store when it ends.
    if (done[t]->load(std::memory_order_acquire)) continue;
    if (now - beat_ns_[t].load(std::memory_order_relaxed) > deadline.count() * 1000000)
      return kNames[t];
  }
  return "";
}

void Pipeline::SetTestHang(const std::string& thread, std::chrono::milliseconds after) {
  hang_thread_ = thread == "capture"     ? kCapture
                 : thread == "valuation" ? kValuation
                 : thread == "spool"     ? kSpool
                                         : -1;
  hang_after_ns_ = NowNs() + after.count() * 1000000;
}

Status Pipeline::SwapSelection(const config::SelectionConfig& selection) {
  // The kernel's width (scorer_.dim()) is fixed at Create and never written
  // again, so this thread may read it while the valuation thread scores.
  auto next = valuation::MakeSelector(selection, scorer_.dim());
  if (!next.ok()) return next.status();
  if ((*next)->max_held() + 1 > held_capacity_)
    return InvalidArgument("the new policy may hold " + std::to_string((*next)->max_held()) +
                           " frames, more than the " + std::to_string(held_capacity_ - 1) +
                           " the buffers were sized for at start: needs a restart");
  // release: pairs with the valuation thread's acquire exchange.
  valuation::Selector* previous =
      next_selector_.exchange(next->release(), std::memory_order_acq_rel);
  delete previous;  // a swap the valuation thread never took
  std::lock_guard lock(selection_mu_);
  selection_ = selection;
  return Status::Ok();
}

config::SelectionConfig Pipeline::selection() const {
  std::lock_guard lock(selection_mu_);
  return selection_;
}

void Pipeline::AttachUplink(std::function<void()> on_stored,
                            const std::atomic<std::uint64_t>* uplink_extra_bytes) {
  on_stored_ = std::move(on_stored);
  uplink_extra_ = uplink_extra_bytes;
}

void Pipeline::Start() {
  for (auto& b : beat_ns_) b.store(NowNs(), std::memory_order_relaxed);
  capture_ = std::thread([this] { CaptureLoop(); });
  valuation_ = std::thread([this] { ValuationLoop(); });
  spool_ = std::thread([this] { SpoolLoop(); });
}

void Pipeline::RequestStop() {
  stop_requested_.store(true, std::memory_order_release);
}

void Pipeline::Join() {
  for (std::thread* t : {&capture_, &valuation_, &spool_})
    if (t->joinable()) t->join();
}

Status Pipeline::error() const {
  std::lock_guard<std::mutex> lock(error_mu_);
  return error_;
}

void Pipeline::Fail(Status s) {
  {
    std::lock_guard<std::mutex> lock(error_mu_);
    if (error_.ok()) error_ = s;
  }
  Log(kErr, "%s", s.message().c_str());
  RequestStop();
}

// ---------------------------------------------------------------- capture

void Pipeline::CaptureLoop() {
  const auto every = static_cast<std::uint64_t>(config_.valuation.score_every);
  const bool wait_for_slots = config_.camera.pace == "max";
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

// -------------------------------------------------------------- valuation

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
      config_.camera.pace !=
          "max")  // at "max" the clock between frames measures this machine, not the scene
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
  const bool run_head = model && (detect_countdown_ == 0 || head_gradient_);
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
  // A frame the head skips keeps the last count and has no change.
  slot_detections_[slot] = {last_objects_, 0};
  const bool counts = detect_countdown_ == 0;  // the event and density policies' turn
  if (!counts) --detect_countdown_;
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
  detect_countdown_ = static_cast<std::uint64_t>(config_.learning.detect_every - 1);
  // Changes are counted within a segment: after a gap, loop or reopen the
  // scene before is not the scene now.
  const std::uint64_t segment = frame.segment + segment_bump_;
  const int changes =
      segment == previous_boxes_segment_ ? learning::ObjectChanges(previous_boxes_, boxes) : 0;
  last_objects_ = static_cast<int>(boxes.size());
  slot_detections_[slot] = {last_objects_, changes};
  previous_boxes_ = std::move(boxes);  // at most DecodeOptions::max_detections
  previous_boxes_segment_ = segment;
  counters_.frames_detected.fetch_add(1, std::memory_order_relaxed);
  counters_.objects_detected.fetch_add(static_cast<std::uint64_t>(last_objects_),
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
    auto buffer = TakeBuffer();
    if (!buffer.ok()) return buffer.status();
    FS_RETURN_IF_ERROR(Encode(frame, jpegs_[*buffer]));
    auto free_held =
        std::find_if(held_.begin(), held_.end(), [](const Held& h) { return !h.used; });
    if (free_held == held_.end())
      return Internal("valuation: the selector holds more frames than it said");
    *free_held =
        Held{score.seq, *buffer, RecordOf(score, frame), SteadyNs(frame.captured_mono), true};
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
    auto buffer = TakeBuffer();
    if (!buffer.ok()) return buffer.status();
    FS_RETURN_IF_ERROR(Encode(pool_[slot], jpegs_[*buffer]));
    return SendToSpool(*buffer, RecordOf(*score, pool_[slot]), SteadyNs(pool_[slot].captured_mono));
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
  if (!frame.jpeg.empty()) {
    out.assign(frame.jpeg.begin(), frame.jpeg.end());  // as the camera encoded it
    return Status::Ok();
  }
  try {
    const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY,
                                     static_cast<int>(config_.store.jpeg_quality)};
    if (!cv::imencode(".jpg", frame.bgr, out, params)) return Internal("JPEG encoding failed");
  } catch (const cv::Exception& e) {
    return Internal(std::string("JPEG encoding failed: ") + e.what());
  }
  jpeg_bytes_estimate_ = out.size();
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

// ------------------------------------------------------------------ spool

bool Pipeline::ResumeAllowed(std::uint64_t next_bytes) {
  // Room for a frame like the one that did not fit: retention empties the
  // spool only to its low-water mark, so a fixed margin could exceed it.
  if (static_cast<std::int64_t>(store_->spool_bytes() + next_bytes) > store_->quota_bytes())
    return false;
  // A store opened on a full disk reconciles first (store.h).
  if (!store_->reconciled()) {
    if (!store_->FinishReconcile().ok()) return false;
    for (const std::string& note : store_->reconcile_report().notes)
      Log(kNotice, "store: %s", note.c_str());
    // Release: pairs with the uplink's acquire (Counters::store_reconciled).
    counters_.store_reconciled.store(true, std::memory_order_release);
  }
  // The disk: the reserve first (selection must never eat the space the
  // database needs on a full disk), then room for the frame.
  if (store_->reserve_bytes() > 0 && !store_->HoldReserve()) return false;
  counters_.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  return store_->FreeBytes() >= static_cast<std::int64_t>(next_bytes) + kResumeMarginBytes;
}

void Pipeline::SpoolLoop() {
  counters_.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
  Clock::time_point paused_since{};
  std::uint64_t lost_in_episode = 0;
  std::uint64_t refused_bytes = 0;  // the frame that found the spool full
  bool reference_unsaved = false;   // reference_rows_ handed over, not yet saved
  int reference_failures = 0;
  Clock::time_point next_reference_try{};
  counters_.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  // Once per episode. A full disk gives the reserve to the database at
  // once: retention's marks and evictions, the uplink's labels and the
  // counts must still be written (docs/store-schema.md, "A full disk").
  auto pause = [&](const Status& why, bool disk) {
    if (counters_.selection_paused.exchange(true, std::memory_order_relaxed)) return;
    paused_since = Clock::now();
    lost_in_episode = 0;
    counters_.disk_full.store(disk, std::memory_order_relaxed);
    if (!disk) {
      LogEvent(kWarning, kMsgSpoolQuotaReached, {}, "selection paused: %s", why.message().c_str());
      return;
    }
    // The store may have released it already, to record the frame whose
    // row met the full disk (Store::AddSelected); the gauge, refreshed from
    // the file every second, still says it was held. A start without room
    // for it released nothing.
    const bool released =
        store_->ReleaseReserve() || counters_.reserve_held.load(std::memory_order_relaxed);
    counters_.reserve_held.store(false, std::memory_order_relaxed);
    LogEvent(kWarning, kMsgDiskFull,
             {{"FRAMESCOPE_FREE_BYTES", std::to_string(store_->FreeBytes())}},
             "selection paused: the disk under store.dir is full: %s%s", why.message().c_str(),
             released ? "; released the store.reserve_bytes reserve so the database can still "
                        "record and evict"
                      : "");
    // Retention now, with the reserve's room: it may free what it can.
    retention_.Tick(*store_, counters_, /*quota_reached=*/true);
  };
  // Release: pairs with the uplink's acquire (Counters::store_reconciled).
  counters_.store_reconciled.store(store_->reconciled(), std::memory_order_release);
  // A start on a full disk (the store opened unreconciled, or reconciled
  // with the reserve's room), or one with no room for the reserve:
  // selection waits until the store is reconciled and the reserve held.
  if (!store_->reconciled()) {
    pause(Unavailable("the store could not reconcile at start (" +
                      (store_->reconcile_report().notes.empty()
                           ? std::string("disk full")
                           : store_->reconcile_report().notes.back()) +
                      ")"),
          /*disk=*/true);
  } else if (store_->reserve_bytes() > 0 && !store_->reserve_held()) {
    pause(
        Unavailable("no room for store.reserve_bytes = " + std::to_string(store_->reserve_bytes()) +
                    " (" + std::to_string(store_->FreeBytes()) + " bytes free)"),
        /*disk=*/true);
  }
  while (true) {
    Beat(kSpool);
    retention_.Tick(*store_, counters_, /*quota_reached=*/false);
    // The FL-MMD reference, handed over once: saved, or retried every 10 s
    // until it is (a full disk must not lose it for good; issue 21). The
    // warning is logged once, the success after a failure too.
    if (reference_ready_.exchange(false, std::memory_order_acquire)) reference_unsaved = true;
    if (reference_unsaved && Clock::now() >= next_reference_try) {
      Status s = store_->SaveReference(backbone_.dim(), reference_rows_);
      if (s.ok()) {
        reference_unsaved = false;
        if (reference_failures > 0)
          Log(kNotice, "saved the FL-MMD reference after %d failed tries", reference_failures);
      } else {
        if (reference_failures++ == 0)
          Log(kWarning, "could not save the FL-MMD reference (retrying every 10 s): %s",
              s.message().c_str());
        next_reference_try = Clock::now() + std::chrono::seconds(10);
      }
    }
    if (counters_.selection_paused.load(std::memory_order_relaxed)) {
      const auto now = Clock::now();
      if (ResumeAllowed(refused_bytes)) {
        counters_.selection_paused.store(false, std::memory_order_relaxed);
        counters_.disk_full.store(false, std::memory_order_relaxed);
        refused_bytes = 0;
        auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now - paused_since).count();
        counters_.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms),
                                                std::memory_order_relaxed);
        LogEvent(kNotice, kMsgSpoolSpaceBack,
                 {{"FRAMESCOPE_FRAMES_LOST", std::to_string(lost_in_episode)}},
                 "selection resumed after %lld ms (%llu selected frames not stored meanwhile)",
                 static_cast<long long>(ms), static_cast<unsigned long long>(lost_in_episode));
      }
    }
    auto item = to_spool_.TryPop();
    if (!item) {
      // acquire: pairs with the valuation thread's release store; all its
      // pushes happen before, so one more TryPop sees the last of them.
      if (!valuation_done_.load(std::memory_order_acquire)) {
        to_spool_notify_.Wait(kWaitSlice, [this] {
          return !to_spool_.EmptyApprox() || valuation_done_.load(std::memory_order_acquire);
        });
        continue;
      }
      item = to_spool_.TryPop();
      if (!item) break;
    }
    {
      std::span<const std::uint8_t> bytes(jpegs_[item->buffer].data(), item->bytes);
      // Paused for the disk: not even tried, since the free space is the
      // released reserve's, the database's (ResumeAllowed ends this).
      const bool disk_full = counters_.disk_full.load(std::memory_order_relaxed);
      auto id = disk_full ? Result<std::int64_t>(Unavailable("the disk under store.dir is full"))
                          : store_->AddSelected(item->record, bytes);
      if (!disk_full && !id.ok() && id.status().code() == Code::kUnavailable) {
        // Retention may make room now (it also runs whenever the spool is
        // past its high-water mark, so this is rare): one more try.
        retention_.Tick(*store_, counters_, /*quota_reached=*/true);
        id = store_->AddSelected(item->record, bytes);
      }
      if (id.ok()) {
        counters_.frames_selected.fetch_add(1, std::memory_order_relaxed);
        counters_.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
        const std::int64_t durable_ns = NowNs();
        const auto latency = static_cast<std::uint64_t>(durable_ns - item->scored_ns);
        counters_.score_to_durable_ns_sum.fetch_add(latency, std::memory_order_relaxed);
        StoreMax(counters_.score_to_durable_ns_max, latency);
        counters_.score_to_durable.Observe(latency);
        // Includes the time the selector held the frame (block-topk waits
        // for the end of its block): what an operator waits for.
        const auto end_to_end = static_cast<std::uint64_t>(durable_ns - item->captured_ns);
        counters_.capture_to_durable_ns_sum.fetch_add(end_to_end, std::memory_order_relaxed);
        StoreMax(counters_.capture_to_durable_ns_max, end_to_end);
        counters_.capture_to_durable.Observe(end_to_end);
        LogEvent(kInfo, kMsgFrameSelected,
                 {{"FRAMESCOPE_SEQ", std::to_string(item->record.seq)},
                  {"FRAMESCOPE_VALUE", std::to_string(item->record.value)},
                  {"FRAMESCOPE_BYTES", std::to_string(item->bytes)}},
                 "selected seq %llu value %.6g (%u bytes)",
                 static_cast<unsigned long long>(item->record.seq), item->record.value,
                 item->bytes);
        if (on_stored_) on_stored_();
        // Its row met the full disk and went into the reserve's room.
        if (store_->last_refusal() == store::Refusal::kDiskFull)
          pause(Unavailable("recording seq " + std::to_string(item->record.seq) +
                            " met a full disk; it was recorded in the room of the reserve"),
                /*disk=*/true);
      } else if (id.status().code() == Code::kUnavailable) {
        refused_bytes = std::max<std::uint64_t>(refused_bytes, item->bytes);
        pause(retention_.shortfall().empty()
                  ? id.status()
                  : Status(id.status().code(),
                           id.status().message() + "; retention: " + retention_.shortfall()),
              disk_full || store_->last_refusal() == store::Refusal::kDiskFull);
        ++lost_in_episode;
        counters_.frames_lost_to_pause.fetch_add(1, std::memory_order_relaxed);
      } else {
        Fail(id.status());
      }
      // Cannot fail: the ring holds every buffer there is.
      [[maybe_unused]] bool back = spool_returns_.TryPush(item->buffer);
    }
  }
  if (counters_.selection_paused.load(std::memory_order_relaxed)) {
    auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - paused_since).count();
    counters_.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms),
                                            std::memory_order_relaxed);
  }
  retention_.RefreshCounts(*store_, counters_);  // the exit's textfile counts every frame
  // release: pairs with Finished()'s acquire load in the main thread.
  spool_done_.store(true, std::memory_order_release);
}

}  // namespace framescope::daemon
