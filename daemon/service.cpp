#include "service.h"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "fleet_identity.h"
#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/base/version.h"
#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "framescope/oracle/client.h"
#include "framescope/store/store.h"
#include "framescope/valuation/feature_csv.h"
#include "metrics.h"
#include "reload_plan.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using Json = nlohmann::json;

// Watchdog deadlines: a live thread beats at least every 100 ms plus one
// frame's work (pipeline), or once a second / once per request (uplink).
constexpr milliseconds kPipelineDeadline{10000};
constexpr milliseconds kControlDeadline{10000};
static_assert(ControlServer::kHandlerBound < kControlDeadline,
              "a request that waits its whole bound must not look like a hung thread");
// The learning thread beats every 200 ms, and per frame while it validates.
constexpr milliseconds kLearningDeadline{30000};

// learning.trainer, or the framescope-train installed next to framescoped.
std::string TrainerPath(const config::LearningConfig& l) {
  if (!l.trainer.empty()) return l.trainer;
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) return "/usr/bin/framescope-train";
  std::string path(self, static_cast<std::size_t>(n));
  return path.substr(0, path.rfind('/')) + "/framescope-train";
}

std::uint64_t Get(const std::atomic<std::uint64_t>& a) {
  return a.load(std::memory_order_relaxed);
}

ControlServer::Reply ControlFailure(const char* code, std::string message) {
  ControlServer::Reply reply;
  reply.ok = false;
  reply.error = {code, std::move(message)};
  return reply;
}

ControlServer::Reply ControlResult(nlohmann::json result) {
  ControlServer::Reply reply;
  reply.result = std::move(result);
  return reply;
}

}  // namespace

Service::Service(std::string config_path, const config::Config& config)
    : config_path_(std::move(config_path)),
      config_(config),
      config_store_dir_(config.store.dir),
      started_(Clock::now()),
      start_time_seconds_(
          std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
              .count()) {}

Service::~Service() {
  if (control_) control_->Stop();
  std::lock_guard lock(uplink_mu_);
  uplink_.reset();
}

Result<std::unique_ptr<Service>> Service::Create(const std::string& config_path,
                                                 const config::Config& config,
                                                 const std::string& models_dir) {
  std::unique_ptr<Service> s(new Service(config_path, config));
  SetLogThreshold(PriorityOf(config.log.level));
  FS_ASSIGN_OR_RETURN(auto pipeline, Pipeline::Create(config, models_dir));
  s->pipeline_ = std::move(pipeline);
  for (const std::string& note : s->pipeline_->reconcile_report().notes)
    Log(kWarning, "store: %s", note.c_str());
  Service* raw = s.get();
  // The wake and the byte count go through the service, so they survive an
  // uplink replaced by a reload.
  s->pipeline_->AttachUplink(
      [raw] {
        std::lock_guard lock(raw->uplink_mu_);
        if (raw->uplink_) raw->uplink_->Wake();
      },
      &s->uplink_stats_.bytes_up_beyond_jpegs);
  FS_RETURN_IF_ERROR(s->StartUplink(config));
  if (config.learning.enabled && config.valuation.backbone.model == "builtin:thumbnail") {
    Log(kNotice,
        "learning off: the on-vehicle detector needs a CNN backbone "
        "(valuation.backbone.model = \"builtin:thumbnail\" has no feature map)");
  } else if (config.learning.enabled) {
    Learner::Options o;
    o.learning = config.learning;
    o.backbone = config.valuation.backbone;
    o.store_dir = config.store.dir;
    o.models_dir = models_dir;
    o.trainer = TrainerPath(config.learning);
    Pipeline* p = s->pipeline_.get();
    o.frames_captured = [p] { return Get(p->counters().frames_captured); };
    o.source_ended = [p] { return p->counters().source_ended.load(std::memory_order_relaxed); };
    o.open_phase_evictions = [p] {
      return p->counters().frames_evicted_open_phase.load(std::memory_order_relaxed);
    };
    o.labels_in_flight = [raw]() -> std::uint64_t {
      std::lock_guard lock(raw->uplink_mu_);
      if (!raw->uplink_ ||
          raw->uplink_stats_.state.load(std::memory_order_relaxed) != oracle::CircuitState::kOk)
        return 0;
      return Get(raw->uplink_stats_.frames_pending);
    };
    o.install = [p](std::shared_ptr<const DetectorModel> m) { p->SetDetector(std::move(m)); };
    FS_ASSIGN_OR_RETURN(auto learner, Learner::Create(std::move(o)));
    s->learner_ = std::move(learner);
  }
  // Retention keeps frames for learning only when a learner runs.
  s->pipeline_->SetStorePolicy(config.store, s->learner_ != nullptr);
  const config::Policy policy = config.selection.policy;
  if ((policy == config::Policy::kEvent || policy == config::Policy::kDensity) &&
      (!s->learner_ || s->learner_->StatusJson()["active_version"].is_null()))
    Log(kWarning,
        "selection.policy = \"%s\" ranks frames by the on-vehicle detector, and there is no "
        "model yet (learning off, or no learning.head): every frame counts 0 objects until the "
        "first retrain, so each block selects its earliest frames",
        std::string(config::Name(policy)).c_str());
  FS_ASSIGN_OR_RETURN(auto control, ControlServer::Create(config.control.socket,
                                                          [raw](const ipc::ControlRequest& r) {
                                                            return raw->Handle(r);
                                                          }));
  s->control_ = std::move(control);
  return s;
}

Status Service::StartUplink(const config::Config& config) {
  const auto& o = config.oracle;
  std::unique_ptr<oracle::Uplink> next;
  if (!o.url.empty()) {
    auto token = oracle::LoadToken(o.token_file);
    if (!token.ok()) return token.status();
    if (o.insecure)
      Log(kWarning,
          "oracle.insecure = true: the oracle's TLS certificate and host name are NOT verified "
          "(lab use only)");
    if (token->empty())
      Log(kWarning,
          "oracle: no bearer token (oracle.token_file is empty and there is no "
          "credential oracle-token); the oracle will likely refuse");
    FS_ASSIGN_OR_RETURN(auto who, ResolveFleetIdentity(config));
    oracle::UplinkOptions u;
    u.client.url = o.url;
    u.client.from = {who.vehicle_id, who.camera};
    u.client.user_agent = who.user_agent;
    u.client.model = o.model;
    u.client.token = std::move(token).value();
    u.client.ca_file = o.ca_file;
    u.client.client_cert_file = o.client_cert;
    u.client.client_key_file = o.client_key;
    u.client.insecure = o.insecure;
    u.client.connect_timeout_ms = o.connect_timeout_ms;
    u.client.timeout_ms = o.timeout_ms;
    u.store_dir = config.store.dir;
    u.batch_frames = o.batch_frames;
    u.batch_max_delay_ms = o.batch_max_delay_ms;
    u.backoff_max_ms = o.backoff_max_ms;
    u.stats = &uplink_stats_;
    u.store_ready = [c = &pipeline_->counters()] {
      return c->store_reconciled.load(std::memory_order_acquire);  // Counters::store_reconciled
    };
    u.log = [](int priority, const oracle::UplinkEvent& e, std::string_view m) {
      const auto p = static_cast<Priority>(priority);
      const int len = static_cast<int>(m.size());
      switch (e.kind) {
        case oracle::UplinkEvent::kBatchUploaded:
          LogEvent(p, kMsgBatchUploaded,
                   {{"FRAMESCOPE_BATCH", std::to_string(e.frames)},
                    {"FRAMESCOPE_BYTES", std::to_string(e.bytes_up)},
                    {"FRAMESCOPE_BYTES_DOWN", std::to_string(e.bytes_down)}},
                   "%.*s", len, m.data());
          break;
        case oracle::UplinkEvent::kUnreachable:
          LogEvent(p, kMsgOracleUnreachable, {{"FRAMESCOPE_BATCH", std::to_string(e.frames)}},
                   "%.*s", len, m.data());
          break;
        case oracle::UplinkEvent::kBack:
          LogEvent(p, kMsgOracleBack, {{"FRAMESCOPE_FAILURES", std::to_string(e.frames)}}, "%.*s",
                   len, m.data());
          break;
        case oracle::UplinkEvent::kFrameRejected:
          LogEvent(p, kMsgFrameRejected, {{"FRAMESCOPE_FRAME_ID", std::to_string(e.frame_id)}},
                   "%.*s", len, m.data());
          break;
        case oracle::UplinkEvent::kOther:
          Log(p, "%.*s", len, m.data());
          break;
      }
    };
    FS_ASSIGN_OR_RETURN(auto created, oracle::Uplink::Create(u));
    next = std::move(created);
  }
  std::unique_ptr<oracle::Uplink> previous;
  {
    std::lock_guard lock(uplink_mu_);
    previous = std::move(uplink_);
    uplink_ = std::move(next);
  }
  // Outside the lock: destroying the old uplink cancels an upload in
  // flight, whose frames go back to 'pending' in its last Finish.
  previous.reset();
  return Status::Ok();
}

int Service::Run(int signal_fd) {
  if (const char* hang = std::getenv("FRAMESCOPE_TEST_HANG"); hang && *hang) {
    Log(kWarning, "test fault armed: the %s thread hangs after 3 s", hang);
    pipeline_->SetTestHang(hang, milliseconds(3000));
  }
  const auto& c = config_;
  const std::string& camera = pipeline_->camera_description();
  std::string oracle = c.oracle.url.empty() ? "none (frames stay pending)" : c.oracle.url;
  if (auto who = ResolveFleetIdentity(c); who.ok() && !c.oracle.url.empty())
    oracle += " as vehicle " + who->vehicle_id + ", camera " + who->camera;
  LogEvent(kNotice, kMsgStarted, {{"FRAMESCOPE_CAMERA", c.camera.source}},
           "started: %s%s%s%s, store %s, policy %s at rate %g, %zu frame slots, oracle %s, "
           "control %s",
           c.camera.source.c_str(), camera.empty() ? "" : " (", camera.c_str(),
           camera.empty() ? "" : ")", c.store.dir.c_str(),
           std::string(config::Name(c.selection.policy)).c_str(), c.selection.rate,
           pipeline_->pool_slots(), oracle.c_str(), control_->path().c_str());
  pipeline_->Start();
  {
    std::lock_guard lock(uplink_mu_);
    if (uplink_) uplink_->Start();
  }
  if (learner_) learner_->Start();
  control_->Start();
  // The camera is open, the store reconciled, the socket listening.
  notify_.Ready();
  Tick(true);

  int signals_seen = 0;
  bool& draining = draining_;
  auto uplink_finished = [&] {
    std::lock_guard lock(uplink_mu_);
    return !uplink_ || uplink_->Finished();
  };
  while (true) {
    if (pipeline_->Finished() && !draining) {
      std::lock_guard lock(uplink_mu_);
      if (!uplink_ || signals_seen > 0) break;
      // The source ended (at_end = "exit"): upload what is pending, then exit.
      draining = true;
      Log(kNotice, "camera source ended: uploading what is pending (at most %lld ms)",
          static_cast<long long>(config_.oracle.drain_timeout_ms));
      uplink_->Drain(Clock::now() + milliseconds(config_.oracle.drain_timeout_ms));
    }
    if (draining && uplink_finished()) break;
    if (signals_seen > 0 && pipeline_->Finished() && uplink_finished()) break;
    {
      std::lock_guard lock(uplink_mu_);
      if (uplink_ && uplink_->Finished() && !draining && signals_seen == 0) {
        // The uplink thread ended on its own: the store failed under it.
        Log(kErr, "uplink stopped: %s; stopping", uplink_->error().message().c_str());
        notify_.Stopping();
        pipeline_->RequestStop();
        ++signals_seen;
      }
    }
    bool reload = false;
    {
      std::lock_guard lock(reload_mu_);
      reload = std::exchange(reload_requested_, false);
    }
    if (reload) Reload();
    Tick(false);
    pollfd p{signal_fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    signalfd_siginfo info;
    if (::read(signal_fd, &info, sizeof info) != sizeof info) continue;
    if (info.ssi_signo == SIGHUP) {
      Reload();
      continue;
    }
    if (++signals_seen == 1) {
      notify_.Stopping();
      Log(kNotice, "%s: stopping the camera, draining",
          strsignal(static_cast<int>(info.ssi_signo)));
      pipeline_->RequestStop();
      if (learner_) learner_->RequestStop();  // a trainer checkpoints meanwhile
      // An upload in flight is cancelled; its frames stay pending on disk.
      std::lock_guard lock(uplink_mu_);
      if (uplink_) uplink_->RequestStop();
    } else {
      // Every write of the store is atomic (see store.h): leaving now is as
      // safe as kill -9, and what is in flight was never counted.
      Log(kWarning, "second signal: exiting without draining");
      ::_exit(1);
    }
  }
  if (learner_) {
    // Before the pipeline goes: the learning thread may still swap its model.
    learner_->RequestStop();
    learner_->Join();
  }
  pipeline_->Join();
  control_->Stop();
  {
    std::lock_guard lock(uplink_mu_);
    if (uplink_) {
      uplink_->RequestStop();
      uplink_->Join();
    }
  }
  if (!config_.metrics.textfile.empty()) WriteMetrics(Clock::now());  // the final counters
  std::string counters = pipeline_->counters().Format();
  const Json stats = StatsJson();
  for (const auto& [k, v] : stats.at("uplink").items()) counters += k + " " + v.dump() + "\n";
  for (char* line = std::strtok(counters.data(), "\n"); line; line = std::strtok(nullptr, "\n"))
    Log(kInfo, "%s", line);
  Status err = pipeline_->error();
  {
    std::lock_guard lock(uplink_mu_);
    if (err.ok() && uplink_) err = uplink_->error();
  }
  LogEvent(err.ok() ? kNotice : kErr, kMsgStopped, {}, "stopped%s%s", err.ok() ? "" : ": ",
           err.message().c_str());
  return err.ok() ? 0 : 1;
}

void Service::Reload() {
  notify_.Reloading();
  std::string outcome;
  auto next = config::LoadFile(config_path_);
  if (!next.ok()) {
    outcome = "rejected: " + next.status().message();
    LogEvent(kErr, kMsgConfigRejected, {{"FRAMESCOPE_CONFIG", config_path_}},
             "config reload rejected, keeping the running config: %s",
             next.status().message().c_str());
  } else {
    const auto changes = config::Diff(config_, *next);
    ReloadPlan plan = PlanReload(changes);
    config::Config applied = config_;
    if (plan.selection) {
      Status s = pipeline_->SwapSelection(next->selection);
      if (s.ok()) {
        applied.selection = next->selection;
      } else {
        Log(kWarning, "config reload: selection.* not applied: %s", s.message().c_str());
        plan.Defer("selection.");
      }
    }
    if (plan.oracle && draining_) {
      // The source ended and the uplink is draining to exit: a new one
      // would not drain. The change takes effect at the next start.
      plan.Defer("oracle.");
    } else if (plan.oracle) {
      config::Config with_oracle = applied;
      with_oracle.oracle = next->oracle;
      Status s = StartUplink(with_oracle);
      if (s.ok()) {
        applied.oracle = next->oracle;
      } else {
        Log(kErr, "config reload: oracle.* not applied: %s (the uplink keeps its old settings)",
            s.message().c_str());
        (void)StartUplink(applied);
        plan.Defer("oracle.");
      }
      std::lock_guard lock(uplink_mu_);
      if (uplink_) uplink_->Start();
    }
    if (plan.store_limits) {
      applied.store.quota_bytes = next->store.quota_bytes;
      applied.store.retain_high_water = next->store.retain_high_water;
      applied.store.retain_low_water = next->store.retain_low_water;
      applied.store.retain_learning_share = next->store.retain_learning_share;
      applied.store.retain_max_age_hours = next->store.retain_max_age_hours;
      applied.store.reserve_bytes = next->store.reserve_bytes;
      pipeline_->SetStorePolicy(applied.store, learner_ != nullptr);
    }
    if (plan.log_level) {
      SetLogThreshold(PriorityOf(next->log.level));
      applied.log = next->log;
    }
    const std::vector<std::string>& live = plan.live;
    const std::vector<std::string>& restart = plan.restart;
    for (const auto& ch : changes) {
      const bool now = std::find(live.begin(), live.end(), ch.path) != live.end();
      Log(kNotice, "config reload: %s = %s -> %s: %s", ch.path.c_str(), ch.before.c_str(),
          ch.after.c_str(), now ? "applied" : "needs a restart");
    }
    {
      std::lock_guard lock(config_mu_);
      config_ = applied;
    }
    outcome = "ok: " + std::to_string(live.size()) + " key(s) applied, " +
              std::to_string(restart.size()) + " need a restart";
    LogEvent(kNotice, kMsgConfigReloaded, {{"FRAMESCOPE_CONFIG", config_path_}},
             "config reloaded from %s: %s", config_path_.c_str(), outcome.c_str());
  }
  notify_.Ready();
  std::lock_guard lock(reload_mu_);
  last_reload_ = outcome;
  ++reload_generation_;
  reload_cv_.notify_all();
}

void Service::Tick(bool force) {
  const auto now = Clock::now();
  if (force || now - last_tick_ >= milliseconds(1000)) {
    const std::uint64_t captured = Get(pipeline_->counters().frames_captured);
    if (last_tick_ != Clock::time_point{}) {
      const double dt = std::chrono::duration<double>(now - last_tick_).count();
      fps_.store(dt > 0 ? static_cast<double>(captured - last_captured_) / dt : 0,
                 std::memory_order_relaxed);
    }
    last_captured_ = captured;
    last_tick_ = now;
    notify_.Status(StatusLine());
  }
  if (!config_.metrics.textfile.empty() &&
      (force || now - last_metrics_ >= milliseconds(config_.metrics.interval_ms)))
    WriteMetrics(now);
  // The watchdog: only while every thread is alive.
  const auto interval = notify_.watchdog_interval();
  if (!interval || now - last_watchdog_ < *interval) return;
  std::string stuck = pipeline_->StuckThread(kPipelineDeadline);
  const std::int64_t now_ns = now.time_since_epoch().count();
  if (stuck.empty() && now_ns - control_->last_beat_ns() > kControlDeadline.count() * 1000000)
    stuck = "control";
  if (stuck.empty() && learner_ && !learner_->Finished() &&
      now_ns - learner_->last_beat_ns() > kLearningDeadline.count() * 1000000)
    stuck = "learning";
  {
    std::lock_guard lock(uplink_mu_);
    const auto deadline_ns =
        (config_.oracle.timeout_ms + config_.oracle.connect_timeout_ms + 5000) * 1000000;
    if (stuck.empty() && uplink_ && !uplink_->Finished() &&
        now_ns - uplink_->last_beat_ns() > deadline_ns)
      stuck = "uplink";
  }
  if (!stuck.empty()) {
    if (stuck != stuck_)
      Log(kErr,
          "watchdog: the %s thread has not reported in time; withholding WATCHDOG=1 so "
          "systemd restarts the service",
          stuck.c_str());
    stuck_ = stuck;
    return;
  }
  stuck_.clear();
  last_watchdog_ = now;
  notify_.Watchdog();
}

void Service::WriteMetrics(Clock::time_point now) {
  last_metrics_ = now;
  MetricsContext context;
  context.version = framescope::Version();
  context.start_time_seconds = start_time_seconds_;
  context.paused_by_operator = pipeline_->paused();
  {
    std::lock_guard lock(uplink_mu_);
    if (uplink_) {
      context.uplink_state =
          oracle::CircuitStateLabel(uplink_stats_.state.load(std::memory_order_relaxed));
    }
  }
  Status s = WriteTextfile(config_.metrics.textfile,
                           PrometheusText(StatsJson(), pipeline_->counters(), context));
  if (!s.ok() && !metrics_failing_) Log(kWarning, "%s", s.message().c_str());  // once per episode
  metrics_failing_ = !s.ok();
}

std::string Service::StatusLine() const {
  const Counters& c = pipeline_->counters();
  const std::uint64_t scored = Get(c.frames_scored), selected = Get(c.frames_selected);
  char line[256];
  std::string uplink = "uplink off";
  {
    std::lock_guard lock(uplink_mu_);
    if (uplink_)
      uplink = "uplink " + std::string(oracle::CircuitStateWords(
                               uplink_stats_.state.load(std::memory_order_relaxed)));
  }
  // The store's count: right whether or not the uplink runs.
  uplink += ", " + std::to_string(Get(c.frames_pending)) + " pending";
  std::snprintf(line, sizeof line,
                "%s %.1f fps, scored %llu, selected %llu (%.1f%%), spool %s, %s, %s",
                pipeline_->paused()                                   ? "paused,"
                : !c.camera_available.load(std::memory_order_relaxed) ? "camera lost, reopening;"
                : Get(c.frames_captured) == 0                         ? "starting,"
                : c.disk_full.load(std::memory_order_relaxed)         ? "disk full,"
                : c.selection_paused.load(std::memory_order_relaxed)  ? "spool full,"
                                                                      : "capturing",
                fps_.load(std::memory_order_relaxed), static_cast<unsigned long long>(scored),
                static_cast<unsigned long long>(selected),
                scored ? 100.0 * static_cast<double>(selected) / static_cast<double>(scored) : 0.0,
                FormatBytes(static_cast<double>(Get(c.spool_bytes))).c_str(), uplink.c_str(),
                learner_ ? learner_->StatusWord().c_str() : "learning off");
  return line;
}

Json Service::StatsJson() const {
  Json j = pipeline_->counters().ToJson();
  const oracle::UplinkStats& u = uplink_stats_;
  j["uplink"] = {{"uploads_ok", Get(u.uploads_ok)},
                 {"uploads_failed", Get(u.uploads_failed)},
                 {"frames_labeled", Get(u.frames_labeled)},
                 {"frames_rejected", Get(u.frames_rejected)},
                 {"labels", Get(u.labels)},
                 {"uplink_bytes_up", Get(u.bytes_up)},
                 {"uplink_bytes_down", Get(u.bytes_down)}};
  return j;
}

Json Service::StatusJson() const {
  config::Config c;
  {
    std::lock_guard lock(config_mu_);
    c = config_;
  }
  const auto sel = pipeline_->selection();
  Json j;
  j["pid"] = ::getpid();
  j["uptime_s"] = std::chrono::duration<double>(Clock::now() - started_).count();
  j["status"] = StatusLine();
  j["camera"] = {{"source", c.camera.source}, {"fps", fps_.load(std::memory_order_relaxed)}};
  j["selection"] = {{"policy", config::Name(sel.policy)},
                    {"rate", sel.rate},
                    {"block_frames", sel.block_frames},
                    {"frames_per_hour", sel.frames_per_hour},
                    {"uplink_bytes_per_hour", sel.uplink_bytes_per_hour},
                    {"paused_by_operator", pipeline_->paused()},
                    {"paused_spool_full",
                     pipeline_->counters().selection_paused.load(std::memory_order_relaxed)}};
  const Counters& pc = pipeline_->counters();
  j["spool"] = {{"dir", c.store.dir},
                {"bytes", Get(pc.spool_bytes)},
                {"quota_bytes", c.store.quota_bytes},
                {"frames_pending", Get(pc.frames_pending)},
                {"oldest_pending_age_s", pc.OldestPendingAgeS()},
                {"frames_retained", Get(pc.frames_retained)},
                {"retained_bytes", Get(pc.retained_bytes)},
                {"frames_evicted", Get(pc.frames_evicted)},
                {"evicted_bytes", Get(pc.evicted_bytes)},
                {"disk_full", pc.disk_full.load(std::memory_order_relaxed)},
                {"reserve_bytes", c.store.reserve_bytes},
                {"reserve_held", pc.reserve_held.load(std::memory_order_relaxed)}};
  {
    std::lock_guard lock(uplink_mu_);
    j["uplink"] = {{"enabled", uplink_ != nullptr},
                   {"url", c.oracle.url},
                   {"state", uplink_ ? std::string(oracle::CircuitStateWords(
                                           uplink_stats_.state.load(std::memory_order_relaxed)))
                                     : std::string("off")},
                   {"batch_frames", c.oracle.batch_frames}};
    // What an operator acts on when the uplink is not ok: why the last
    // attempt failed, how long ago, and when the next one is due.
    const auto now_ns = std::chrono::steady_clock::now().time_since_epoch().count();
    const auto failure = uplink_stats_.last_failure();
    j["uplink"]["last_error"] = failure.message;
    j["uplink"]["last_error_age_s"] = failure.message.empty()
                                          ? Json(nullptr)
                                          : Json(1e-9 * double(now_ns - failure.at_steady_ns));
    const std::int64_t next = uplink_stats_.next_attempt_steady_ns.load(std::memory_order_relaxed);
    j["uplink"]["next_attempt_in_s"] =
        next == 0 || !uplink_ ? Json(nullptr) : Json(std::max(0.0, 1e-9 * double(next - now_ns)));
  }
  j["capacities"] = {{"frame_pool_slots", pipeline_->pool_slots()},
                     {"control_clients", ControlServer::kMaxClients}};
  j["control"] = {{"socket", control_->path()},
                  {"socket_activated", control_->socket_activated()},
                  {"requests_served", control_->requests_served()},
                  {"requests_refused", control_->requests_refused()}};
  j["model"] = learner_ ? learner_->StatusJson() : Json(nullptr);
  j["counters"] = StatsJson();
  return j;
}

ControlServer::Reply Service::Handle(const ipc::ControlRequest& r) {
  // The control commands (docs/operations.md, "Control socket"): one handler
  // each; a name not here is an error that echoes (a bounded part of) it.
  using CommandFn = ControlServer::Reply (Service::*)(const ipc::ControlRequest&);
  static constexpr struct {
    const char* name;
    CommandFn run;
  } kCommands[] = {
      {"status", &Service::HandleStatus},
      {"stats", &Service::HandleStats},
      {"pause", &Service::HandlePause},
      {"resume", &Service::HandlePause},
      {"select-now", &Service::HandleSelectNow},
      {"flush", &Service::HandleFlush},
      {"reload", &Service::HandleReload},
      {"retrain", &Service::HandleRetrain},
      {"model-list", &Service::HandleModelList},
      {"model-rollback", &Service::HandleModelRollback},
      {"profile-build", &Service::HandleProfileBuild},
  };
  for (const auto& c : kCommands)
    if (r.command == c.name) return (this->*c.run)(r);
  return ControlFailure("unknown_command", "unknown command '" + r.command.substr(0, 64) + "'");
}

ControlServer::Reply Service::HandleStatus(const ipc::ControlRequest&) {
  return ControlResult(StatusJson());
}

ControlServer::Reply Service::HandleStats(const ipc::ControlRequest&) {
  return ControlResult(StatsJson());
}

ControlServer::Reply Service::HandlePause(const ipc::ControlRequest& r) {
  const bool pause = r.command == "pause";
  pipeline_->SetPaused(pause);
  Log(kNotice, "selection %s by the operator", pause ? "paused" : "resumed");
  return ControlResult({{"paused", pipeline_->paused()}});
}

ControlServer::Reply Service::HandleSelectNow(const ipc::ControlRequest&) {
  pipeline_->SelectNext();
  return ControlResult({{"selected_so_far", Get(pipeline_->counters().frames_selected)}});
}

ControlServer::Reply Service::HandleFlush(const ipc::ControlRequest&) {
  std::lock_guard lock(uplink_mu_);
  if (!uplink_) return ControlFailure("unavailable", "no oracle configured (oracle.url is empty)");
  uplink_->Flush();
  return ControlResult({{"pending", Get(uplink_stats_.frames_pending)}});
}

ControlServer::Reply Service::HandleReload(const ipc::ControlRequest&) {
  std::unique_lock lock(reload_mu_);
  const std::uint64_t generation = reload_generation_;
  reload_requested_ = true;
  // Bounded below the control thread's watchdog deadline; a reload still
  // running then finishes on its own, and says so in the journal.
  if (!reload_cv_.wait_for(lock, ControlServer::kHandlerBound,
                           [&] { return reload_generation_ != generation; }))
    return ControlFailure("failed", "the reload did not finish within " +
                                        std::to_string(ControlServer::kHandlerBound.count()) +
                                        " s; it goes on, and the journal says how it ended");
  if (last_reload_.rfind("ok", 0) != 0) return ControlFailure("failed", last_reload_);
  return ControlResult({{"outcome", last_reload_}});
}

ControlServer::Reply Service::NoLearner() {
  return ControlFailure("unavailable",
                        "learning is off (learning.enabled = false, or the thumbnail backbone)");
}

ControlServer::Reply Service::HandleRetrain(const ipc::ControlRequest&) {
  if (!learner_) return NoLearner();
  learner_->RequestRetrain();
  Log(kNotice, "retrain asked by the operator");
  ControlServer::Reply reply = ControlResult(learner_->StatusJson());
  reply.result["requested"] = true;
  return reply;
}

ControlServer::Reply Service::HandleModelList(const ipc::ControlRequest&) {
  if (!learner_) return NoLearner();
  auto list = learner_->ListModels();
  if (!list.ok()) return ControlFailure("failed", list.status().message());
  return ControlResult(std::move(list).value());
}

ControlServer::Reply Service::HandleModelRollback(const ipc::ControlRequest& r) {
  if (!learner_) return NoLearner();
  const auto v = r.args.find("version");
  if (v == r.args.end() || !v->is_number_integer() || v->get<std::int64_t>() <= 0)
    return ControlFailure("bad_request", "model-rollback needs {\"version\": N}, N >= 1");
  auto done = learner_->Rollback(v->get<std::int64_t>());
  if (!done.ok()) return ControlFailure("failed", done.status().message());
  return ControlResult(std::move(done).value());
}

// The frozen FL-MMD reservoir, as a profile file other vehicles can use
// (valuation.mmd.profile), written into the state directory.
ControlServer::Reply Service::HandleProfileBuild(const ipc::ControlRequest&) {
  std::size_t dim = 0;
  std::vector<double> rows;
  Status s = store::ReadSavedReference(config_store_dir_, dim, rows);
  if (!s.ok()) return ControlFailure("failed", s.message());
  const std::string dir = config_store_dir_ + "/profiles";
  if (::mkdir(dir.c_str(), 0750) != 0 && errno != EEXIST)
    return ControlFailure("failed", "cannot create '" + dir + "': " + std::strerror(errno));
  const auto ms =
      std::chrono::duration_cast<milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count();
  const std::string path = dir + "/profile-" + std::to_string(ms) + ".csv";
  const std::string text = valuation::FeatureCsvText(rows, dim, valuation::kProfileComment);
  // 0644: framescope-eval and other users read profiles.
  if (Status w = WriteFileDurably(path, text, FileAccess::kWorldReadable); !w.ok())
    return ControlFailure("failed", w.message());
  Log(kNotice, "FL-MMD profile of %zu frames written to %s", rows.size() / dim, path.c_str());
  return ControlResult({{"path", path}, {"frames", rows.size() / dim}, {"dim", dim}});
}

}  // namespace framescope::daemon
