// The learning thread (learner.h): creation, start and stop, and its loop.
#include "learner.h"

#include <sys/resource.h>

#include <cerrno>

#include "framescope/hal/machine_probes.h"
#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "learner_internal.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
using namespace learner_internal;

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

}  // namespace framescope::daemon
