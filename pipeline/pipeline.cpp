#include "framescope/pipeline/pipeline.h"

#include "capture_stage.h"
#include "framescope/learning/head_gradient.h"
#include "framescope/valuation/reference_loader.h"
#include "kernel_statistics.h"
#include "spool_stage.h"
#include "stage_links.h"
#include "valuation_stage.h"

// Creation, start and stop; every other call goes to the stage that owns
// what it changes.
namespace framescope::pipeline {

using internal::Stage;

namespace {
// Slots: the configured queue plus the frames valuation holds until their
// scores are final (at most w + 1, plus a spare).
std::size_t PoolSlots(const config::Config& c) {
  return static_cast<std::size_t>(c.camera.ring_frames + c.valuation.window + 2);
}
}  // namespace

Pipeline::Pipeline() = default;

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
  const std::string kernel_feature =
      internal::KernelFeatureIdentity(config.valuation, backbone, kernel_dim);
  if (config.valuation.features == config::FeatureScaling::kStandardised)
    FS_RETURN_IF_ERROR(internal::RestoreKernelStatistics(*store, kernel_feature, scorer));
  FS_ASSIGN_OR_RETURN(auto selector, valuation::MakeSelector(config.selection, kernel_dim));
  FS_ASSIGN_OR_RETURN(auto to_valuation_notify, ipc::Notifier::Create());
  FS_ASSIGN_OR_RETURN(auto to_spool_notify, ipc::Notifier::Create());
  FS_ASSIGN_OR_RETURN(auto slot_freed_notify, ipc::Notifier::Create());

  std::unique_ptr<Pipeline> p(new Pipeline());
  // JPEG buffers: one per frame the selector may hold, one per spool queue
  // place, and two for the frame being encoded.
  const std::size_t jpeg_buffers = selector->max_held() + internal::kSpoolQueueFrames + 2;
  p->links_ = std::make_unique<internal::StageLinks>(
      config, source->frame_size(), PoolSlots(config), jpeg_buffers, std::move(to_valuation_notify),
      std::move(to_spool_notify), std::move(slot_freed_notify));
  // The hand-over's vectors at their width now: no copy allocates later.
  p->links_->statistics.feature = kernel_feature;
  p->links_->statistics.mean.assign(kernel_dim, 0.0);
  p->links_->statistics.var.assign(kernel_dim, 0.0);
  // The saved first frames are pooled unit features, for `profile build`: a
  // head-gradient daemon has none to give.
  const bool save_reference =
      saved.empty() && config.valuation.mmd.profile.empty() && !head_gradient;
  const std::size_t reference_dim = backbone.dim();
  p->capture_ = std::make_unique<internal::CaptureStage>(*p->links_, std::move(source));
  p->valuation_ = std::make_unique<internal::ValuationStage>(
      *p->links_, std::move(backbone), std::move(scorer), std::move(selector), save_reference);
  p->spool_ = std::make_unique<internal::SpoolStage>(*p->links_, std::move(store), reference_dim);
  return p;
}

Pipeline::~Pipeline() {
  if (!links_) return;
  RequestStop();
  Join();
}

void Pipeline::AttachUplink(std::function<void()> on_stored,
                            const std::atomic<std::uint64_t>* uplink_extra_bytes) {
  spool_->SetOnStored(std::move(on_stored));
  valuation_->AttachUplinkExtra(uplink_extra_bytes);
}

void Pipeline::Start() {
  links_->ResetBeats();
  capture_thread_ = std::thread([this] { capture_->Run(); });
  valuation_thread_ = std::thread([this] { valuation_->Run(); });
  spool_thread_ = std::thread([this] { spool_->Run(); });
}

void Pipeline::RequestStop() {
  links_->RequestStop();
}

bool Pipeline::Finished() const {
  // acquire: pairs with the spool stage's release store as it ends.
  return links_->spool_done.load(std::memory_order_acquire);
}

void Pipeline::Join() {
  for (std::thread* t : {&capture_thread_, &valuation_thread_, &spool_thread_})
    if (t->joinable()) t->join();
}

Status Pipeline::error() const {
  return links_->error();
}
const Counters& Pipeline::counters() const {
  return links_->counters;
}
const std::string& Pipeline::camera_description() const {
  return capture_->description();
}

std::string Pipeline::StuckThread(std::chrono::milliseconds deadline) const {
  return links_->StuckStage(deadline);
}

void Pipeline::SetTestHang(const std::string& thread, std::chrono::milliseconds after) {
  for (Stage s : {Stage::kCapture, Stage::kValuation, Stage::kSpool})
    if (thread == internal::StageName(s)) links_->SetTestHang(s, after);
}

Status Pipeline::SwapSelection(const config::SelectionConfig& selection) {
  return valuation_->SwapSelection(selection);
}
config::SelectionConfig Pipeline::selection() const {
  return valuation_->selection();
}
void Pipeline::SetPaused(bool paused) {
  valuation_->SetPaused(paused);
}
bool Pipeline::paused() const {
  return valuation_->paused();
}
void Pipeline::SelectNext() {
  valuation_->SelectNext();
}
void Pipeline::SetDetector(std::shared_ptr<const DetectorModel> model) {
  valuation_->SetDetector(std::move(model));
}
void Pipeline::SetStorePolicy(const config::StoreConfig& store, bool learning_runs) {
  spool_->SetStorePolicy(store, learning_runs);
}
const store::ReconcileReport& Pipeline::reconcile_report() const {
  return spool_->reconcile_report();
}
std::size_t Pipeline::pool_slots() const {
  return links_->pool.size();
}

}  // namespace framescope::pipeline
