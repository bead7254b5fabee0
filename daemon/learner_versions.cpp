// The model versions (learner.h): loading one, importing learning.head,
// installing the active one, rollback, and what ListModels and the status
// report.

#include <algorithm>
#include <cerrno>

#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "learner.h"
#include "learner_internal.h"
#include "model_pruning.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
using namespace learner_internal;

Result<std::shared_ptr<const DetectorModel>> Learner::LoadModel(
    const store::ModelRecord& record) const {
  const std::string path = options_.store_dir + "/" + record.dir + "/head.json";
  FS_ASSIGN_OR_RETURN(auto head, learning::DetectionHead::Load(path));
  const std::string why = Mismatch(head.backbone(), options_.backbone, options_.models_dir);
  if (!why.empty()) return InvalidArgument(path + ": " + why);
  auto model = std::make_shared<DetectorModel>();
  model->version = record.version;
  model->head = std::move(head);
  return std::shared_ptr<const DetectorModel>(std::move(model));
}
Status Learner::CheckMapOutput(const std::string& output) {
  if (!backbone_) {
    FS_ASSIGN_OR_RETURN(auto b, valuation::Backbone::Load(options_.backbone, options_.models_dir));
    backbone_.emplace(std::move(b));
  }
  return backbone_->SetMapOutput(output);
}
Status Learner::ImportInitialHead() {
  // A relative directory is one of the models directory (centernet-head:
  // the pretrained CenterNet's own output layers, tools/models/export_head.py).
  const std::string& dir = options_.learning.head;
  auto head = ReadInitialHead(options_.learning, options_.models_dir);
  if (!head.ok()) return head.status();
  const std::string why = Mismatch(head->backbone(), options_.backbone, options_.models_dir);
  if (!why.empty()) return InvalidArgument("learning.head = \"" + dir + "\": " + why);
  if (Status map = CheckMapOutput(head->backbone().output); !map.ok())
    return InvalidArgument("learning.head = \"" + dir + "\": " + map.message());
  const std::string name = "initial-" + std::to_string(UnixMs());
  FS_RETURN_IF_ERROR(MakeDir(models_root_ + "/" + name));
  FS_RETURN_IF_ERROR(head->Save(models_root_ + "/" + name + "/head.json"));
  store::ModelRecord r;
  r.created_at_ms = UnixMs();
  r.phase = 0;
  r.dir = "models/" + name;
  r.note = "imported from " + dir;
  FS_ASSIGN_OR_RETURN(auto version, registry_->Add(r));
  FS_RETURN_IF_ERROR(registry_->Promote(version, r.note));
  LogEvent(kNotice, kMsgModelPromoted,
           {{"FRAMESCOPE_MODEL_VERSION", std::to_string(version)}, {"FRAMESCOPE_PHASE", "0"}},
           "model v%lld promoted: the initial head from learning.head = %s",
           static_cast<long long>(version), dir.c_str());
  return Status::Ok();
}
void Learner::InstallActive() {
  auto active = registry_->Active();
  if (!active.ok() || !*active) {
    if (!active.ok()) Log(kErr, "learning: %s", active.status().message().c_str());
    return;
  }
  auto model = LoadModel(**active);
  if (!model.ok()) {
    Log(kErr, "learning: the active model v%lld cannot be used (%s); running without a model",
        static_cast<long long>((*active)->version), model.status().message().c_str());
    return;
  }
  active_ = *model;
  active_version_.store(active_->version, std::memory_order_relaxed);
  if (options_.install) options_.install(active_);
}
void Learner::ServeRollback() {
  std::int64_t version = 0;
  {
    std::lock_guard lock(mu_);
    if (!rollback_to_) return;
    version = *rollback_to_;
    rollback_to_.reset();
  }
  Status result = Status::Ok();
  Json reply;
  auto list = registry_->List();
  if (!list.ok()) {
    result = list.status();
  } else {
    auto it = std::find_if(list->begin(), list->end(),
                           [&](const store::ModelRecord& r) { return r.version == version; });
    if (it == list->end()) {
      result = NotFound("no model version " + std::to_string(version));
    } else if (ModelDirGone(options_.store_dir, *it)) {
      result = NotFound("model version " + std::to_string(version) + "'s directory " + it->dir +
                        " was removed (learning.keep_models = " +
                        std::to_string(options_.learning.keep_models) + " keeps only the newest)");
    } else {
      // Loaded before the registry changes: a damaged version never becomes active.
      auto model = LoadModel(*it);
      if (!model.ok()) {
        result = model.status();
      } else {
        result = registry_->Rollback(version, "rolled back by the operator");
        if (result.ok()) {
          const std::int64_t previous = active_ ? active_->version : 0;
          active_ = *model;
          active_version_.store(version, std::memory_order_relaxed);
          if (options_.install) options_.install(active_);
          LogEvent(kNotice, kMsgModelRolledBack,
                   {{"FRAMESCOPE_MODEL_VERSION", std::to_string(version)},
                    {"FRAMESCOPE_PREVIOUS_VERSION", std::to_string(previous)}},
                   "model rolled back to v%lld by the operator (v%lld retired)",
                   static_cast<long long>(version), static_cast<long long>(previous));
          reply = {{"active", version}, {"retired", previous}};
        }
      }
    }
  }
  std::lock_guard lock(mu_);
  rollback_result_ = result;
  rollback_reply_ = reply;
  ++rollback_generation_;
  cv_.notify_all();
}
Result<Json> Learner::Rollback(std::int64_t version) {
  std::unique_lock lock(mu_);
  if (done_.load(std::memory_order_acquire)) return Unavailable("the learning thread has stopped");
  const std::uint64_t generation = rollback_generation_;
  rollback_to_ = version;
  cv_.notify_all();
  if (!cv_.wait_for(lock, std::chrono::seconds(20), [&] {
        return rollback_generation_ != generation || done_.load(std::memory_order_acquire);
      }))
    return Unavailable(
        "the rollback did not finish within 20 s (the learning thread is busy "
        "validating); try again");
  if (rollback_generation_ == generation) return Unavailable("the learning thread has stopped");
  if (!rollback_result_->ok()) return *rollback_result_;
  return rollback_reply_;
}
Result<Json> Learner::ListModels() const {
  FS_ASSIGN_OR_RETURN(auto registry, store::ModelRegistry::Open(options_.store_dir));
  FS_ASSIGN_OR_RETURN(auto list, (registry)->List());
  Json versions = Json::array();
  for (const auto& r : list) {
    Json v = {{"version", r.version},
              {"state", store::ModelStateName(r.state)},
              {"created_at_ms", r.created_at_ms},
              {"phase", r.phase},
              {"parent", r.parent},
              {"dir", options_.store_dir + "/" + r.dir},
              {"train_frames", r.train_frames},
              {"replay_frames", r.replay_frames},
              {"validation_frames", r.validation_frames},
              {"map50", r.map50 ? Json(*r.map50) : Json(nullptr)},
              {"parent_map50", r.parent_map50 ? Json(*r.parent_map50) : Json(nullptr)},
              {"note", r.note}};
    const Json metrics = Json::parse(r.metrics, nullptr, false);
    if (metrics.is_object()) v["metrics"] = metrics;
    versions.push_back(std::move(v));
  }
  const std::int64_t active = active_version_.load(std::memory_order_relaxed);
  return Json{{"active", active ? Json(active) : Json(nullptr)}, {"versions", versions}};
}
Json Learner::StatusJson() const {
  const std::int64_t active = active_version_.load(std::memory_order_relaxed);
  std::lock_guard lock(mu_);
  return {{"active_version", active ? Json(active) : Json(nullptr)},
          {"state", state_text_},
          {"idle", idle_reason_},
          {"step", step_},
          {"steps", steps_}};
}
std::string Learner::StatusWord() const {
  const std::int64_t active = active_version_.load(std::memory_order_relaxed);
  std::string s = active ? "model v" + std::to_string(active) : "model none";
  std::lock_guard lock(mu_);
  if (state_ == State::kTraining || state_ == State::kValidating) s += ", " + state_text_;
  return s;
}

}  // namespace framescope::daemon
