// One retrain (learner.h): starting it (the training set and job.json),
// the trainer child and its command line, validation and the new version's
// record and promotion, pruning old versions.

#include <algorithm>
#include <cerrno>
#include <set>

#include "framescope/base/durable_file.h"
#include "framescope/hal/machine_probes.h"
#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "framescope/learning/manifest.h"
#include "framescope/learning/promotion.h"
#include "framescope/learning/validation.h"
#include "learner.h"
#include "learner_internal.h"
#include "model_pruning.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
using namespace learner_internal;

Status Learner::MaybeStartRetrain(bool asked) {
  if (job_) {
    job_asked_ = job_asked_ || asked;
    // Trained but not yet validated when the daemon stopped: validate now.
    if (Exists(training_dir_ + "/head.json") && Exists(training_dir_ + "/train.json"))
      return FinishRetrain(0);
    return SpawnTrainer();
  }
  FS_ASSIGN_OR_RETURN(auto versions, registry_->List());
  const std::vector<std::int64_t> cuts = learning::PhaseCuts(versions);
  auto last = registry_->LastLabelingUpload();
  if (!last.ok()) return last.status();
  const std::int64_t after = cuts.empty() ? 0 : cuts.back();
  std::vector<store::LabeledFrame> fresh;
  if (*last > after) {
    FS_ASSIGN_OR_RETURN(auto labeled, registry_->Labeled(after, *last));
    fresh = std::move(labeled);
  }
  const auto need = static_cast<std::size_t>(options_.learning.min_new_labels);
  // A quota too small for `need` new frames: retention has evicted some no
  // retrain covered, so `need` can never be on disk at once. Train on what
  // there is (at least kQuotaBoundFloor frames, or `need` if smaller).
  const std::uint64_t evicted = options_.open_phase_evictions ? options_.open_phase_evictions() : 0;
  constexpr std::size_t kQuotaBoundFloor = 10;
  const bool quota_bound =
      evicted > open_evictions_at_retrain_ && fresh.size() >= std::min(need, kQuotaBoundFloor);
  if (fresh.size() < need && !quota_bound) {
    const std::string state = "waiting for labels (" + std::to_string(fresh.size()) + " of " +
                              std::to_string(need) + " since the last retrain)";
    if (asked)
      Log(kNotice,
          "learning: retrain asked, not started: %zu frames labelled since the last "
          "retrain, learning.min_new_labels = %zu",
          fresh.size(), need);
    SetState(State::kWaitingForLabels, state);
    return Status::Ok();
  }
  if (fresh.size() < need)
    Log(kNotice,
        "learning: retraining on the %zu frames labelled since the last retrain, fewer than "
        "learning.min_new_labels = %zu: the spool (store.quota_bytes) cannot hold more, and "
        "retention evicted %llu such frames",
        fresh.size(), need, static_cast<unsigned long long>(evicted - open_evictions_at_retrain_));
  open_evictions_at_retrain_ = evicted;
  FS_ASSIGN_OR_RETURN(auto marked, registry_->MarkedPhases());
  std::set<std::int64_t> marked_numbers;
  for (const auto& m : marked) marked_numbers.insert(m.number);
  std::vector<learning::Phase> phases;
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    const int number = static_cast<int>(k + 1);
    FS_ASSIGN_OR_RETURN(auto labeled, registry_->PhaseFrames(number));
    phases.push_back({number, std::move(labeled), marked_numbers.count(number) > 0});
  }
  const int phase = static_cast<int>(cuts.size() + 1);
  phases.push_back({phase, std::move(fresh)});
  SetState(State::kBuilding, "building the training set of phase " + std::to_string(phase));
  const learning::TrainingSet set = learning::BuildTrainingSet(phases, options_.learning, rng_);
  if (set.new_frames == 0)
    return Unavailable("phase " + std::to_string(phase) +
                       ": no new frame left to train on (all held out or unreadable)");

  FS_RETURN_IF_ERROR(MakeDir(training_dir_));
  EmptyDir(training_dir_);  // what a crash before job.json left
  FS_RETURN_IF_ERROR(learning::WriteManifest(training_dir_ + "/manifest.jsonl", set.entries));
  Job job;
  job.phase = phase;
  job.after_upload_id = after;
  job.last_upload_id = *last;
  if (active_) {
    job.parent = active_->version;
    for (const auto& v : versions)
      if (v.version == active_->version) job.parent_dir = options_.store_dir + "/" + v.dir;
  }
  job.seed = rng_() >> 33;  // 31 bits: any trainer parses it as a non-negative int
  job.new_frames = set.new_frames;
  job.replay_frames = set.replay_frames;
  job.validation_frames = set.validation_frames;
  // job.json last: its presence says the manifest is complete.
  FS_RETURN_IF_ERROR(WriteFileDurably(training_dir_ + "/job.json", job.ToJson().dump() + "\n"));
  job_ = std::make_unique<Job>(job);
  job_asked_ = asked;
  std::string why;
  {
    std::lock_guard lock(mu_);
    why = asked ? "asked by the operator" : idle_reason_;
  }
  LogEvent(kNotice, kMsgRetrainStarted,
           {{"FRAMESCOPE_PHASE", std::to_string(phase)},
            {"FRAMESCOPE_TRAIN_FRAMES", std::to_string(set.new_frames)},
            {"FRAMESCOPE_REPLAY_FRAMES", std::to_string(set.replay_frames)},
            {"FRAMESCOPE_VALIDATION_FRAMES", std::to_string(set.validation_frames)}},
           "retrain of phase %d (%s): %d new frames, %d replayed from earlier phases, %d held "
           "out for validation%s, warm start from %s",
           phase, why.c_str(), set.new_frames, set.replay_frames, set.validation_frames,
           set.unreadable_frames
               ? (", " + std::to_string(set.unreadable_frames) + " unreadable left out").c_str()
               : "",
           job.parent ? ("v" + std::to_string(job.parent)).c_str() : "a fresh head");
  return SpawnTrainer();
}
std::vector<std::string> Learner::TrainerCommand() const {
  const auto& l = options_.learning;
  const auto& b = options_.backbone;
  std::string classes;
  for (std::int64_t c : l.classes) classes += (classes.empty() ? "" : ",") + std::to_string(c);
  char lr[32];
  std::snprintf(lr, sizeof lr, "%.9g", l.learning_rate);
  std::vector<std::string> argv = {
      options_.trainer,
      "--manifest",
      training_dir_ + "/manifest.jsonl",
      "--out",
      training_dir_,
      "--steps",
      std::to_string(l.steps),
      "--batch",
      std::to_string(l.batch),
      "--learning-rate",
      lr,
      "--negative-cells",
      std::to_string(l.negative_cells),
      "--seed",
      std::to_string(job_->seed),
      "--classes",
      classes,
      "--models-dir",
      options_.models_dir,
      "--backbone",
      b.model,
      "--output",
      b.output,
      "--input",
      std::to_string(b.input_width) + "x" + std::to_string(b.input_height)};
  if (!job_->parent_dir.empty()) {
    argv.push_back("--model");
    argv.push_back(job_->parent_dir);
  }
  return argv;
}
Status Learner::SpawnTrainer() {
  FS_ASSIGN_OR_RETURN(auto child, TrainerProcess::Spawn(TrainerCommand(),
                                                        static_cast<int>(options_.learning.nice)));
  trainer_ = std::move(child);
  {
    std::lock_guard lock(mu_);
    state_ = State::kTraining;
    state_text_ = "training phase " + std::to_string(job_->phase);
  }
  Log(kInfo, "learning: trainer %s started (pid %d, nice %lld, idle I/O)", options_.trainer.c_str(),
      static_cast<int>(trainer_->pid()), static_cast<long long>(options_.learning.nice));
  return Status::Ok();
}
Status Learner::FinishRetrain(int exit_code) {
  Status s = ValidateAndRecord(exit_code);
  PruneModels();
  return s;
}
// Bounded disk: the active version and the newest learning.keep_models
// others keep their directories (model_pruning.h). A failure is logged,
// not fatal: the directories stay until the next retrain tries again.
void Learner::PruneModels() {
  auto pruned = PruneModelDirs(*registry_, options_.store_dir, options_.learning.keep_models);
  if (!pruned.ok()) {
    Log(kWarning, "learning: %s", pruned.status().message().c_str());
    return;
  }
  if (pruned->versions.empty()) return;
  std::string list;
  for (std::int64_t v : pruned->versions) list += (list.empty() ? "v" : ", v") + std::to_string(v);
  Log(kInfo,
      "learning: removed the directories of model versions %s (%llu bytes; "
      "learning.keep_models = %lld)",
      list.c_str(), static_cast<unsigned long long>(pruned->bytes),
      static_cast<long long>(options_.learning.keep_models));
}
Status Learner::ValidateAndRecord(int exit_code) {
  trainer_.reset();
  const Job job = *job_;
  const std::string phase = std::to_string(job.phase);
  if (exit_code == kTrainerStopped) {
    int step = 0;
    {
      std::lock_guard lock(mu_);
      step = step_;
      state_ = State::kPaused;
      state_text_ = "retrain of phase " + phase + " paused at step " + std::to_string(step) +
                    ", resumes in the next idle window";
    }
    LogEvent(kNotice, kMsgRetrainPaused,
             {{"FRAMESCOPE_PHASE", phase}, {"FRAMESCOPE_STEP", std::to_string(step)}},
             "retrain of phase %s paused at step %d (checkpointed); it resumes in the next idle "
             "window",
             phase.c_str(), step);
    return Status::Ok();
  }
  // Validate in the training directory first: a stop in the middle leaves
  // the job as it was, and the next start validates again.
  std::optional<learning::DetectionHead> candidate;
  std::string failure;
  learning::ValidationReport report;
  if (exit_code != 0) {
    failure = "the trainer exited with status " + std::to_string(exit_code);
  } else {
    auto head = learning::DetectionHead::Load(training_dir_ + "/head.json");
    if (!head.ok()) {
      failure = head.status().message();
    } else if (std::string why = Mismatch(head->backbone(), options_.backbone, options_.models_dir);
               !why.empty()) {
      failure = "the trainer's head cannot run here: " + why;
    } else if (Status map = CheckMapOutput(head->backbone().output); !map.ok()) {
      failure = "the trainer's head cannot run here: " + map.message();
    } else {
      candidate = std::move(head).value();
    }
  }
  if (candidate) {
    SetState(State::kValidating, "validating phase " + phase);
    FS_ASSIGN_OR_RETURN(auto manifest, learning::ReadManifest(training_dir_ + "/manifest.jsonl"));
    auto r =
        learning::Validate(manifest, *candidate, active_ ? &active_->head : nullptr, *backbone_,
                           static_cast<float>(options_.learning.score_threshold), [this] {
                             Beat();
                             return !stop_.load(std::memory_order_relaxed);
                           });
    if (!r.ok()) {
      if (r.status().code() == Code::kUnavailable) return Status::Ok();  // stopping
      return r.status();
    }
    report = std::move(r).value();
  }

  // The candidate's own directory, then its row.
  const std::string name = "p" + phase + "-" + std::to_string(UnixMs());
  if (::rename(training_dir_.c_str(), (models_root_ + "/" + name).c_str()) != 0)
    return ErrnoStatus("cannot move '" + training_dir_ + "' to '" + name + "'", errno);
  FS_RETURN_IF_ERROR(FsyncDir(models_root_));
  job_.reset();
  job_asked_ = false;
  store::ModelRecord rec;
  rec.created_at_ms = UnixMs();
  rec.parent = job.parent;
  rec.phase = job.phase;
  rec.dir = "models/" + name;
  rec.last_upload_id = job.last_upload_id;
  rec.train_frames = job.new_frames;  // the schema's meaning: new frames only
  rec.replay_frames = job.replay_frames;
  rec.validation_frames = job.validation_frames;
  const double margin = options_.learning.max_regression;
  bool promote = false;
  std::string decision;
  if (!candidate) {
    decision = failure;
  } else {
    rec.map50 = report.candidate.map50;
    if (report.active) rec.parent_map50 = report.active->map50;
    learning::Promotion p = learning::DecidePromotion(
        rec.map50, active_ != nullptr, rec.parent_map50, static_cast<int>(report.frames), margin);
    promote = p.promote;
    decision = std::move(p.reason);
  }
  Json metrics = {{"validation_frames", report.frames},
                  {"decision", decision},
                  {"max_regression", margin},
                  {"candidate", report.candidate.ToJson()}};
  if (report.active) metrics["active"] = report.active->ToJson();
  if (job.parent) metrics["active_version"] = active_ ? active_->version : job.parent;
  rec.metrics = metrics.dump();
  rec.note = decision;
  FS_RETURN_IF_ERROR(
      WriteFileDurably(models_root_ + "/" + name + "/metrics.json", metrics.dump(2) + "\n"));
  FS_ASSIGN_OR_RETURN(auto version, registry_->Add(rec));
  const std::string v = std::to_string(version);
  if (!candidate) {
    FS_RETURN_IF_ERROR(registry_->Reject(version, decision));
    SetState(State::kFailed, "retrain of phase " + phase + " failed");
    LogEvent(kErr, kMsgRetrainFailed,
             {{"FRAMESCOPE_PHASE", phase}, {"FRAMESCOPE_MODEL_VERSION", v}},
             "retrain of phase %s failed: %s; recorded as rejected v%s (its labels count as "
             "covered)",
             phase.c_str(), decision.c_str(), v.c_str());
    return Status::Ok();
  }
  if (!promote) {
    FS_RETURN_IF_ERROR(registry_->Reject(version, decision));
    SetState(State::kRejected, "v" + v + " rejected");
    LogEvent(kWarning, kMsgModelRejected,
             {{"FRAMESCOPE_MODEL_VERSION", v},
              {"FRAMESCOPE_PHASE", phase},
              {"FRAMESCOPE_MAP50", Fixed3(rec.map50)},
              {"FRAMESCOPE_ACTIVE_MAP50", Fixed3(rec.parent_map50)}},
             "model v%s of phase %s rejected: %s; v%lld stays active (v%s is kept in %s)",
             v.c_str(), phase.c_str(), decision.c_str(),
             static_cast<long long>(active_ ? active_->version : 0), v.c_str(), rec.dir.c_str());
    return Status::Ok();
  }
  auto model = std::make_shared<DetectorModel>();
  model->version = version;
  model->head = std::move(*candidate);
  FS_RETURN_IF_ERROR(registry_->Promote(version, decision));
  const std::int64_t previous = active_ ? active_->version : 0;
  active_ = std::move(model);
  active_version_.store(active_->version, std::memory_order_relaxed);
  if (options_.install) options_.install(active_);
  SetState(State::kPromoted, "v" + v + " promoted");
  LogEvent(kNotice, kMsgModelPromoted,
           {{"FRAMESCOPE_MODEL_VERSION", v},
            {"FRAMESCOPE_PHASE", phase},
            {"FRAMESCOPE_MAP50", Fixed3(rec.map50)},
            {"FRAMESCOPE_ACTIVE_MAP50", Fixed3(rec.parent_map50)}},
           "model v%s of phase %s promoted (%s), replacing %s; trained on %lld new and %lld "
           "replayed frames, judged on %d validation frames",
           v.c_str(), phase.c_str(), decision.c_str(),
           previous ? ("v" + std::to_string(previous)).c_str() : "none",
           static_cast<long long>(rec.train_frames), static_cast<long long>(rec.replay_frames),
           report.frames);
  return Status::Ok();
}

}  // namespace framescope::daemon
