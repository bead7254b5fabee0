#include "pipeline.h"

#include "framescope/learning/head_gradient.h"
#include "framescope/valuation/reference_loader.h"
#include "log.h"
#include "pipeline_internal.h"

// Creation, start and stop, and the calls other threads make. Each thread's
// loop is in its own file: capture_thread.cpp, valuation_thread.cpp,
// spool_thread.cpp.
namespace framescope::daemon {

using pipeline_internal::NowNs;

Result<std::unique_ptr<Pipeline>> Pipeline::Create(const config::Config& config,
                                                   const std::string& models_dir) {
  // The store first: it is quick, and its errors (another daemon holds it,
  // the sandbox keeps it read-only) are the likeliest misconfiguration,
  // which must not wait behind the camera and the model loads (over a
  // minute on the VM test's emulated CPU).
  FS_ASSIGN_OR_RETURN(auto store, store::Store::Open(config.store));
  hal::SourceOptions source_options;
  source_options.min_decode_size =
      cv::Size(static_cast<int>(config.valuation.backbone.input_width),
               static_cast<int>(config.valuation.backbone.input_height));
  FS_ASSIGN_OR_RETURN(auto source, hal::OpenSource(config.camera, source_options));
  FS_ASSIGN_OR_RETURN(auto backbone,
                      valuation::Backbone::Load(config.valuation.backbone, models_dir));
  // The kernel's feature: the pooled one, or the head's gradient, whose
  // width is the initial head's (every version after it is trained from it).
  const bool head_gradient = config.valuation.kernel == config::KernelFeature::kHeadGradient;
  std::size_t kernel_dim = backbone.dim();
  if (head_gradient) {
    auto head = ReadInitialHead(config.learning, models_dir);
    if (!head.ok())
      return InvalidArgument("valuation.kernel = \"head-gradient\": " + head.status().message());
    kernel_dim = learning::HeadGradientDim(*head);
  }
  std::vector<double> saved;
  FS_RETURN_IF_ERROR((store)->LoadReference(backbone.dim(), saved));
  if (head_gradient) saved.clear();  // unit features of the pooled kernel: not this space
  FS_ASSIGN_OR_RETURN(auto reference,
                      valuation::LoadReference(config.valuation.mmd, "", kernel_dim, saved));
  FS_ASSIGN_OR_RETURN(auto scorer, valuation::TemporalScorer::Create(
                                       config.valuation, kernel_dim, std::move(reference),
                                       config.selection.block_frames));
  FS_ASSIGN_OR_RETURN(auto selector, valuation::MakeSelector(config.selection, kernel_dim));
  auto n1 = ipc::Notifier::Create();
  auto n2 = ipc::Notifier::Create();
  auto n3 = ipc::Notifier::Create();
  if (!n1.ok()) return n1.status();
  if (!n2.ok()) return n2.status();
  if (!n3.ok()) return n3.status();
  std::unique_ptr<Pipeline> p(new Pipeline(
      config, std::move(source), std::move(backbone), std::move(scorer), std::move(selector),
      std::move(store), std::move(n1).value(), std::move(n2).value(), std::move(n3).value()));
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
    // In declaration order: pool_ and spool_returns_ come before source_ and
    // selector_, so they are sized from the arguments, not yet moved.
    : config_(config),
      pool_(PoolSlots(config),
            [size = source->frame_size()] {
              hal::Frame f;
              f.bgr.create(size, CV_8UC3);
              return f;
            }),
      to_valuation_(ipc::RingCapacityFor(PoolSlots(config))),
      to_valuation_notify_(std::move(to_valuation_notify)),
      to_spool_(ipc::RingCapacityFor(16)),
      to_spool_notify_(std::move(to_spool_notify)),
      spool_returns_(ipc::RingCapacityFor(selector->max_held() + 16 + 2)),
      slot_freed_notify_(std::move(slot_freed_notify)),
      source_(std::move(source)),
      backbone_(std::move(backbone)),
      scorer_(std::move(scorer)),
      selector_(std::move(selector)),
      cadence_(config.learning.detect_every),
      store_(std::move(store)),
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
  head_gradient_ = config.valuation.kernel == config::KernelFeature::kHeadGradient;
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
  FS_ASSIGN_OR_RETURN(auto next, valuation::MakeSelector(selection, scorer_.dim()));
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

}  // namespace framescope::daemon
