// The learning thread (docs/learning.md, "The daemon's loop"): it keeps the
// on-vehicle detector's model versions and retrains the head in idle
// windows.
//
//   every 200 ms   beat; serve a rollback; read the trainer's progress
//   every 1 s      sample the idle conditions (learning/idle_monitor.h)
//   idle (or framescopectl retrain), and >= min_new_labels frames labelled
//   since the last retrain:
//     the training set (learning/training_set.h) goes to store.dir/models/training/
//     as manifest.jsonl, with job.json (what the retrain covers), and the
//     trainer runs as a child (trainer_process.h), warm-started from the
//     active version's directory
//   the idle window ends while it trains (frames arrive, load rises; not for
//   a retrain the operator asked for): SIGTERM; the trainer checkpoints and
//   exits 75; the next window runs the same command, which resumes. A
//   daemon restart resumes it the same way (the job is on disk).
//   trainer exit 0: validation.h on the held-out frames, candidate against
//     the active version; the candidate directory moves to
//     models/p<phase>-<unix ms>/ and becomes a version: promoted when its
//     mean AP@50 is at least the active one's minus max_regression, else
//     rejected (and kept). A trainer that fails is recorded as rejected,
//     with its exit code, so the same labels are not retried forever.
//   promotion and rollback hand the new model to `install`, which swaps it
//   into the valuation thread between two frames.
//
// Every retrain, pause, failure, promotion, rejection and rollback is a
// journal event with its MESSAGE_ID (message_ids.h).
//
// Ownership: owns its registry connection, its own Backbone (for
// validation; OpenCV's Net is one thread's) and the trainer child.
// Thread-safety: Create, Start, RequestStop, Join on the owning thread;
// RequestRetrain, ListModels, Rollback, StatusJson, StatusWord and
// last_beat_ns from any thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/learning/idle_monitor.h"
#include "framescope/learning/training_set.h"
#include "framescope/pipeline/detector_model.h"
#include "framescope/store/model_registry.h"
#include "framescope/valuation/backbone.h"
#include "trainer_process.h"

namespace framescope::daemon {

using pipeline::DetectorModel;
using pipeline::ReadInitialHead;

class Learner {
 public:
  struct Options {
    config::LearningConfig learning;
    config::BackboneConfig backbone;  // the pipeline's: a head must have been made for it
    std::string store_dir;
    std::string models_dir;
    std::string trainer;  // absolute path of the trainer command
    // The pipeline's capture count and "the file source ended" flag.
    std::function<std::uint64_t()> frames_captured;
    std::function<bool()> source_ended;
    // Frames waiting for labels while the oracle is reachable (0 when it is
    // not, or there is no oracle): a retrain waits for them.
    std::function<std::uint64_t()> labels_in_flight;
    // Labelled frames retention evicted before a retrain covered them (its
    // last resort when the quota holds fewer than min_new_labels); null: 0.
    // Once it moves, a retrain takes the new frames there are instead of
    // waiting for min_new_labels that can never all be on disk at once.
    std::function<std::uint64_t()> open_phase_evictions;
    // Swaps the model the valuation thread runs (nullptr: none).
    std::function<void(std::shared_ptr<const DetectorModel>)> install;
    std::string loadavg_path;  // empty: sysinfo(2); tests give a file
    std::string power_supply_dir = "/sys/class/power_supply";
  };

  // Opens the registry and installs the active version. With no active
  // version and learning.head set, imports that head as version 1 (phase 0)
  // first. Errors: a learning.head that cannot be loaded or was made for
  // another backbone (naming the key and the file). An active version whose
  // files are damaged is logged and skipped: the daemon runs without a model.
  static Result<std::unique_ptr<Learner>> Create(Options options);
  ~Learner();
  Learner(const Learner&) = delete;
  Learner& operator=(const Learner&) = delete;

  void Start();
  // A running trainer is asked to checkpoint (SIGTERM) and given 10 s.
  void RequestStop();
  void Join();

  // framescopectl retrain: the next loop starts a retrain whatever the idle
  // conditions (min_new_labels still applies; the journal says when not).
  void RequestRetrain();
  // The versions, oldest first, and which is active (its own connection).
  Result<nlohmann::json> ListModels() const;
  // Done by the learning thread (it owns the swap); waits for it at most 20 s.
  Result<nlohmann::json> Rollback(std::int64_t version);
  nlohmann::json StatusJson() const;
  // For the STATUS line: "model v3", "model v3, training 40/100", "model none".
  std::string StatusWord() const;
  std::int64_t last_beat_ns() const { return beat_ns_.load(std::memory_order_relaxed); }
  bool Finished() const { return done_.load(std::memory_order_acquire); }

 private:
  struct Job;  // job.json: what the retrain in models/training covers

  explicit Learner(Options options);
  void Loop();
  void Beat();
  void ServeRollback();
  Status MaybeStartRetrain(bool asked);
  Status SpawnTrainer();
  Status FinishRetrain(int exit_code);  // ValidateAndRecord, then PruneModels
  Status ValidateAndRecord(int exit_code);
  void PruneModels();
  Result<std::shared_ptr<const DetectorModel>> LoadModel(const store::ModelRecord& record) const;
  Status ImportInitialHead();
  // Whether the daemon's backbone model can produce `output` (the map a
  // head reads); loads this thread's backbone on first use.
  Status CheckMapOutput(const std::string& output);
  void InstallActive();
  std::vector<std::string> TrainerCommand() const;
  // What the learning thread does now, and the sentence STATUS shows for it.
  enum class State {
    kStarting,
    kWaitingForIdle,
    kWaitingForLabels,
    kStartFailed,  // a retrain could not start; retried in 60 s
    kBuilding,     // the training set
    kTraining,
    kPaused,  // the idle window ended; the trainer checkpointed
    kValidating,
    kFailed,
    kRejected,
    kPromoted,
  };
  void SetState(State state, std::string text);

  Options options_;
  std::string models_root_;                         // store_dir/models
  std::string training_dir_;                        // models_root_/training
  std::unique_ptr<store::ModelRegistry> registry_;  // learning thread (and Create)
  std::optional<valuation::Backbone> backbone_;     // learning thread, loaded on first use
  std::shared_ptr<const DetectorModel> active_;     // learning thread
  learning::IdleMonitor idle_;
  std::unique_ptr<TrainerProcess> trainer_;
  std::unique_ptr<Job> job_;  // the retrain on disk, if any
  bool job_asked_ = false;    // the operator asked for it: idle windows do not pause it
  std::mt19937_64 rng_;
  // open_phase_evictions() when the last retrain started (learning thread).
  std::uint64_t open_evictions_at_retrain_ = 0;
  std::uint64_t last_captured_ = 0;
  std::chrono::steady_clock::time_point last_frame_at_;
  std::chrono::steady_clock::time_point last_sample_{};
  bool idle_now_ = false;

  std::atomic<bool> retrain_asked_{false};       // relaxed: a request flag, the loop polls it
  std::atomic<std::int64_t> beat_ns_{0};         // relaxed: a liveness timestamp
  std::atomic<std::int64_t> active_version_{0};  // relaxed: a statistic for STATUS
  std::atomic<bool> stop_{false};
  std::atomic<bool> done_{false};  // release in Loop's end, acquire in Finished

  mutable std::mutex mu_;  // guards the fields below
  std::condition_variable cv_;
  State state_ = State::kStarting;
  std::string state_text_ = "starting";
  std::string idle_reason_;
  int step_ = 0, steps_ = 0;
  std::optional<std::int64_t> rollback_to_;
  std::uint64_t rollback_generation_ = 0;  // bumped when one was served
  std::optional<Status> rollback_result_;
  nlohmann::json rollback_reply_;
  std::thread thread_;
};

}  // namespace framescope::daemon
