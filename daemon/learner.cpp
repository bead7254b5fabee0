#include "learner.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <set>

#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/base/read_file.h"
#include "framescope/hal/machine_probes.h"
#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "framescope/learning/manifest.h"
#include "framescope/learning/promotion.h"
#include "framescope/learning/validation.h"
#include "model_pruning.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
namespace {

using Clock = std::chrono::steady_clock;
using Json = nlohmann::json;

constexpr int kTrainerStopped = 75;  // EX_TEMPFAIL: checkpointed, run the same command again

std::int64_t UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string Fixed3(std::optional<double> v) {
  return v ? FormatFixed(*v, 3) : "none";
}

// Why a head cannot run on the daemon's backbone; empty when it can. The
// head may read another output of the same model than the pooled one (the
// pretrained CenterNet head reads the stride-4 map): whether the model has
// it is checked by loading it (Learner::CheckMapOutput).
std::string Mismatch(const learning::BackboneInfo& head, const config::BackboneConfig& daemon,
                     const std::string& models_dir) {
  if (valuation::ResolveModelPath(head.model, models_dir) !=
          valuation::ResolveModelPath(daemon.model, models_dir) ||
      head.input_width != daemon.input_width || head.input_height != daemon.input_height)
    return "it was made for backbone " + head.model + ":" + head.output + " at " +
           std::to_string(head.input_width) + "x" + std::to_string(head.input_height) +
           ", the daemon runs " + daemon.model + ":" + daemon.output + " at " +
           std::to_string(daemon.input_width) + "x" + std::to_string(daemon.input_height);
  return "";
}

// Removes the plain files of `dir` (the training directory is flat).
void EmptyDir(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name != "." && name != "..") ::unlink((dir + "/" + name).c_str());
  }
  ::closedir(d);
}

Status MakeDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0750) != 0 && errno != EEXIST)
    return ErrnoStatus("cannot create '" + path + "'", errno);
  return Status::Ok();
}

Status FsyncDir(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto fd, OpenDir(path));
  if (::fsync(fd.get()) != 0) return ErrnoStatus("fsync '" + path + "'", errno);
  return Status::Ok();
}

bool Exists(const std::string& path) {
  return ::access(path.c_str(), F_OK) == 0;
}

}  // namespace

struct Learner::Job {
  int phase = 0;
  std::int64_t after_upload_id = 0, last_upload_id = 0;
  std::int64_t parent = 0;  // the version it warm-starts from; 0: a fresh head
  std::string parent_dir;   // absolute; empty: a fresh head
  std::uint64_t seed = 1;
  int new_frames = 0, replay_frames = 0, validation_frames = 0;

  Json ToJson() const {
    return {{"phase", phase},
            {"after_upload_id", after_upload_id},
            {"last_upload_id", last_upload_id},
            {"parent", parent},
            {"parent_dir", parent_dir},
            {"seed", seed},
            {"new_frames", new_frames},
            {"replay_frames", replay_frames},
            {"validation_frames", validation_frames}};
  }
  static Result<Job> Read(const std::string& path) {
    FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "job file"));
    const Json j = Json::parse(text, nullptr, false);
    if (!j.is_object()) return Corrupt(path + ": not a JSON object");
    Job job;
    try {
      job.phase = j.at("phase").get<int>();
      job.after_upload_id = j.at("after_upload_id").get<std::int64_t>();
      job.last_upload_id = j.at("last_upload_id").get<std::int64_t>();
      job.parent = j.at("parent").get<std::int64_t>();
      job.parent_dir = j.at("parent_dir").get<std::string>();
      job.seed = j.at("seed").get<std::uint64_t>();
      job.new_frames = j.at("new_frames").get<int>();
      job.replay_frames = j.at("replay_frames").get<int>();
      job.validation_frames = j.at("validation_frames").get<int>();
    } catch (const Json::exception& e) {
      return Corrupt(path + ": " + e.what());
    }
    return job;
  }
};

Learner::Learner(Options options)
    : options_(std::move(options)),
      models_root_(options_.store_dir + "/models"),
      training_dir_(models_root_ + "/training"),
      idle_(options_.learning.idle),
      rng_(options_.learning.seed > 0 ? static_cast<std::uint64_t>(options_.learning.seed)
                                      : static_cast<std::uint64_t>(UnixMs())) {}

Learner::~Learner() {
  RequestStop();
  Join();
}

Result<std::unique_ptr<Learner>> Learner::Create(Options options) {
  std::unique_ptr<Learner> l(new Learner(std::move(options)));
  FS_ASSIGN_OR_RETURN(auto registry, store::ModelRegistry::Open(l->options_.store_dir));
  l->registry_ = std::move(registry);
  FS_RETURN_IF_ERROR(MakeDir(l->models_root_));
  const std::string job_path = l->training_dir_ + "/job.json";
  if (Exists(job_path)) {
    auto job = Job::Read(job_path);
    if (job.ok()) {
      l->job_ = std::make_unique<Job>(*job);
      Log(kNotice,
          "learning: the retrain of phase %d was interrupted; it resumes in the next "
          "idle window",
          job->phase);
    } else {
      Log(kWarning, "learning: %s; starting that retrain over", job.status().message().c_str());
      EmptyDir(l->training_dir_);
    }
  }
  FS_ASSIGN_OR_RETURN(auto active, l->registry_->Active());
  if (!active && !l->options_.learning.head.empty()) FS_RETURN_IF_ERROR(l->ImportInitialHead());
  l->InstallActive();
  return l;
}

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

void Learner::Start() {
  last_frame_at_ = Clock::now();
  last_captured_ = options_.frames_captured ? options_.frames_captured() : 0;
  Beat();
  thread_ = std::thread([this] { Loop(); });
}

void Learner::RequestStop() {
  stop_.store(true, std::memory_order_relaxed);
  cv_.notify_all();
}

void Learner::Join() {
  if (thread_.joinable()) thread_.join();
}

void Learner::Beat() {
  beat_ns_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
}

void Learner::SetState(State state, std::string text) {
  std::lock_guard lock(mu_);
  state_ = state;
  state_text_ = std::move(text);
}

void Learner::RequestRetrain() {
  retrain_asked_.store(true, std::memory_order_relaxed);
  cv_.notify_all();
}

void Learner::Loop() {
  // This thread runs validation through the backbone: the trainer's low CPU
  // priority (on Linux, setpriority on a thread id applies to that thread
  // only).
  ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()),
                static_cast<int>(options_.learning.nice));
  auto next_attempt = Clock::now();
  bool stopping_trainer = false;  // SIGTERM sent because the idle window ended
  std::vector<std::string> lines;
  while (!stop_.load(std::memory_order_relaxed)) {
    Beat();
    ServeRollback();
    const auto now = Clock::now();
    if (options_.frames_captured) {
      const std::uint64_t captured = options_.frames_captured();
      if (captured != last_captured_) {
        last_captured_ = captured;
        last_frame_at_ = now;
      }
    }
    bool sampled = false;
    if (now - last_sample_ >= std::chrono::seconds(1)) {
      last_sample_ = now;
      sampled = true;
      learning::IdleSample s;
      s.now = now;
      s.since_last_frame = now - last_frame_at_;
      s.source_ended = options_.source_ended && options_.source_ended();
      s.load1 = hal::ReadLoadAverage(options_.loadavg_path);
      s.on_mains = hal::ReadMainsPower(options_.power_supply_dir);
      s.local_minute = hal::LocalMinuteOfDay(std::chrono::system_clock::now());
      s.labels_in_flight = options_.labels_in_flight ? options_.labels_in_flight() : 0;
      idle_now_ = idle_.Update(s);
      std::lock_guard lock(mu_);
      idle_reason_ = idle_.reason();
    }
    if (trainer_) {
      lines.clear();
      trainer_->ReadLines(lines);
      for (const std::string& line : lines) {
        int step = 0, steps = 0;
        if (std::sscanf(line.c_str(), "progress step=%d steps=%d", &step, &steps) == 2) {
          std::lock_guard lock(mu_);
          step_ = step;
          steps_ = steps;
          state_ = State::kTraining;
          state_text_ = "training " + std::to_string(step) + "/" + std::to_string(steps);
        } else if (std::sscanf(line.c_str(), "resumed step=%d", &step) == 1) {
          std::lock_guard lock(mu_);
          step_ = step;
        }
        Log(line.rfind("progress", 0) == 0 ? kDebug : kInfo, "trainer: %s", line.c_str());
      }
      if (auto exit = trainer_->Poll()) {
        // The last lines it wrote before exiting.
        lines.clear();
        trainer_->ReadLines(lines);
        for (const std::string& line : lines) Log(kInfo, "trainer: %s", line.c_str());
        stopping_trainer = false;
        if (Status s = FinishRetrain(*exit); !s.ok()) {
          Log(kErr, "learning: %s", s.message().c_str());
          next_attempt = Clock::now() + std::chrono::seconds(60);
        }
      } else if (!idle_now_ && !job_asked_ && !stopping_trainer) {
        trainer_->Terminate();
        stopping_trainer = true;
        std::string why;
        {
          std::lock_guard lock(mu_);
          why = idle_reason_;
        }
        Log(kNotice, "learning: the idle window ended (%s); asking the trainer to checkpoint",
            why.c_str());
      }
    } else {
      const bool asked = retrain_asked_.exchange(false, std::memory_order_relaxed);
      if (asked || (idle_now_ && sampled && now >= next_attempt)) {
        if (Status s = MaybeStartRetrain(asked); !s.ok()) {
          Log(kErr, "learning: retrain not started: %s", s.message().c_str());
          SetState(State::kStartFailed, "retrain failed to start, retrying in 60 s");
          next_attempt = Clock::now() + std::chrono::seconds(60);
        }
      } else if (!job_) {
        std::lock_guard lock(mu_);
        // A reason to wait that says more than "idle" stays until it changes.
        if (state_ != State::kWaitingForLabels && state_ != State::kStartFailed) {
          state_ = State::kWaitingForIdle;
          state_text_ = "waiting for an idle window";
        }
      }
    }
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::milliseconds(200), [&] {
      return stop_.load(std::memory_order_relaxed) || rollback_to_.has_value() ||
             retrain_asked_.load(std::memory_order_relaxed);
    });
  }
  if (trainer_) {
    // Let it checkpoint: the next start resumes from there.
    trainer_->Terminate();
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    while (!trainer_->Poll() && Clock::now() < deadline) {
      Beat();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (trainer_->Poll() == kTrainerStopped) {
      int step = 0;
      {
        std::lock_guard lock(mu_);
        step = step_;
      }
      Log(kNotice, "learning: the trainer checkpointed at step %d; the next start resumes it",
          step);
    } else {
      Log(kWarning,
          "learning: the trainer did not stop within 10 s; killed (it resumes from "
          "its last checkpoint)");
    }
    trainer_.reset();  // kills and reaps one that is still running
  }
  // Pairs with Finished()'s acquire.
  done_.store(true, std::memory_order_release);
  std::lock_guard lock(mu_);
  cv_.notify_all();
}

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
