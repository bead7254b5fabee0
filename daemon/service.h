// framescoped as a service: owns the pipeline, the uplink, the learning
// thread (learner.h) and the control server, and runs the main thread's loop (daemon(7),
// sd_notify(3)):
//
//   signals   SIGTERM/SIGINT: STOPPING=1, stop the camera, drain, exit;
//             a second one exits at once. SIGHUP: RELOADING=1, reload, READY=1.
//   every 1 s STATUS= line; the metrics
//   watchdog  WATCHDOG=1 at half of WatchdogSec=, only while every thread
//             (capture, valuation, spool, uplink, control, learning) beat within its
//             deadline: a stuck thread makes systemd restart the service
//   READY=1   once the camera, the store and the control socket are up
//
// Reload: the file is parsed and validated first; on error the daemon keeps
// its config and logs why (file:line). On success, key by key: selection.*
// and oracle.* apply live (a new selector between two frames; a new uplink,
// whose in-flight batch goes back to pending), log.level too; every other
// key is logged as needing a restart.
//
// Thread-safety: Run on the main thread; the control handler runs on the
// control thread and touches the pipeline and uplink only through their
// thread-safe calls (the uplink under uplink_mu_).
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>

#include "control_server.h"
#include "framescope/config/config.h"
#include "framescope/oracle/uplink.h"
#include "framescope/pipeline/pipeline.h"
#include "learner.h"
#include "systemd_notify.h"

namespace framescope::daemon {

using pipeline::Pipeline;

class Service {
 public:
  static Result<std::unique_ptr<Service>> Create(const std::string& config_path,
                                                 const config::Config& config,
                                                 const std::string& models_dir);
  ~Service();
  // Blocks until the service stops; the exit code. `signal_fd` is a signalfd
  // for SIGINT, SIGTERM and SIGHUP (blocked in every thread).
  int Run(int signal_fd);

 private:
  Service(std::string config_path, const config::Config& config);
  Status StartUplink(const config::Config& config);
  void Reload();
  void Tick(bool force_status);
  void WriteMetrics(std::chrono::steady_clock::time_point now);
  std::string StatusLine() const;
  nlohmann::json StatsJson() const;
  nlohmann::json StatusJson() const;
  // The control thread's entry: finds the command's handler.
  ControlServer::Reply Handle(const ipc::ControlRequest& request);
  ControlServer::Reply HandleStatus(const ipc::ControlRequest& request);
  ControlServer::Reply HandleStats(const ipc::ControlRequest& request);
  ControlServer::Reply HandlePause(const ipc::ControlRequest& request);  // and resume
  ControlServer::Reply HandleSelectNow(const ipc::ControlRequest& request);
  ControlServer::Reply HandleFlush(const ipc::ControlRequest& request);
  ControlServer::Reply HandleReload(const ipc::ControlRequest& request);
  ControlServer::Reply HandleRetrain(const ipc::ControlRequest& request);
  ControlServer::Reply HandleModelList(const ipc::ControlRequest& request);
  ControlServer::Reply HandleModelRollback(const ipc::ControlRequest& request);
  ControlServer::Reply HandleProfileBuild(const ipc::ControlRequest& request);
  static ControlServer::Reply NoLearner();

  const std::string config_path_;
  config::Config config_;  // main thread; the control thread reads copies under config_mu_
  mutable std::mutex config_mu_;
  const std::string config_store_dir_;  // store.dir needs a restart: fixed
  std::unique_ptr<Pipeline> pipeline_;
  oracle::UplinkStats uplink_stats_;  // outlives every uplink
  mutable std::mutex uplink_mu_;      // guards uplink_ (replaced by a reload)
  std::unique_ptr<oracle::Uplink> uplink_;
  std::unique_ptr<ControlServer> control_;
  std::unique_ptr<Learner> learner_;  // null when learning is off; its calls are thread-safe
  SystemdNotify notify_;
  std::chrono::steady_clock::time_point started_;
  double start_time_seconds_ = 0;  // wall clock, Unix seconds: process_start_time_seconds
  // Reload requested over the control socket: the main thread does it and
  // bumps the generation; the control thread waits for it.
  std::mutex reload_mu_;
  std::condition_variable reload_cv_;
  std::uint64_t reload_generation_ = 0;
  bool reload_requested_ = false;
  std::string last_reload_;  // "ok: ..." or the error
  // Rates for STATUS and status: the counters one tick ago.
  std::uint64_t last_captured_ = 0;
  std::chrono::steady_clock::time_point last_tick_{};
  std::atomic<double> fps_{0};  // main thread writes, control thread reads (relaxed: a statistic)
  std::string stuck_;           // the thread the watchdog is withheld for, if any
  bool draining_ = false;       // main thread: the source ended, the uplink drains
  std::chrono::steady_clock::time_point last_watchdog_{};
  std::chrono::steady_clock::time_point last_metrics_{};
  bool metrics_failing_ = false;
};

}  // namespace framescope::daemon
