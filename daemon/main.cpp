// framescoped: the FrameScope daemon (foreground, logs to stderr).
//   framescoped --config FILE [--models-dir DIR]
//   framescoped --check-config --config FILE     validate, print the effective config, exit 0 or 1
#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "framescope/oracle/uplink.h"
#include "log.h"
#include "pipeline.h"

using framescope::daemon::kErr;
using framescope::daemon::kInfo;
using framescope::daemon::kNotice;
using framescope::daemon::kWarning;
using framescope::daemon::Log;

namespace {

// The uplink, when oracle.url is set; nullptr when it is not.
framescope::Result<std::unique_ptr<framescope::oracle::Uplink>> StartUplink(
    const framescope::config::Config& config, framescope::daemon::Pipeline& pipeline) {
  using framescope::oracle::Uplink;
  const auto& o = config.oracle;
  if (o.url.empty()) return std::unique_ptr<Uplink>();
  auto token = framescope::oracle::LoadToken(o.token_file);
  if (!token.ok()) return token.status();
  if (o.insecure)
    Log(kWarning,
        "oracle.insecure = true: the oracle's TLS certificate and host name are NOT verified "
        "(lab use only)");
  if (token->empty())
    Log(kWarning,
        "oracle: no bearer token (oracle.token_file is empty and there is no "
        "credential oracle-token); the oracle will likely refuse");
  framescope::oracle::UplinkOptions u;
  u.client.url = o.url;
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
  u.log = [](int priority, std::string_view m) {
    Log(static_cast<framescope::daemon::Priority>(priority), "%.*s", static_cast<int>(m.size()),
        m.data());
  };
  auto uplink = Uplink::Create(u);
  if (!uplink.ok()) return uplink.status();
  Uplink* raw = uplink->get();
  pipeline.AttachUplink([raw] { raw->Wake(); }, &raw->stats().bytes_up_beyond_jpegs);
  return uplink;
}

std::string FormatUplinkStats(const framescope::oracle::UplinkStats& s) {
  auto v = [](const std::atomic<std::uint64_t>& a) {
    return std::to_string(a.load(std::memory_order_relaxed));
  };
  return "uploads_ok " + v(s.uploads_ok) + "\nuploads_failed " + v(s.uploads_failed) +
         "\nframes_labeled " + v(s.frames_labeled) + "\nframes_rejected " + v(s.frames_rejected) +
         "\nlabels " + v(s.labels) + "\nuplink_bytes_up " + v(s.bytes_up) + "\nuplink_bytes_down " +
         v(s.bytes_down) + "\nframes_pending " + v(s.frames_pending) + "\n";
}

int Usage() {
  std::fputs(
      "usage: framescoped --config FILE [--models-dir DIR]\n"
      "       framescoped --check-config --config FILE\n",
      stderr);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, models_dir;
  bool check = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--check-config") {
      check = true;
    } else if ((a == "--config" || a == "--models-dir") && i + 1 < argc) {
      (a == "--config" ? config_path : models_dir) = argv[++i];
    } else if (a == "--help" || a == "-h") {
      Usage();
      return 0;
    } else {
      std::fprintf(stderr, "framescoped: unknown argument '%s'\n", a.c_str());
      return Usage();
    }
  }
  if (config_path.empty()) return Usage();
  auto config = framescope::config::LoadFile(config_path);
  if (!config.ok()) {
    std::fprintf(stderr, "framescoped: %s\n", config.status().message().c_str());
    return 1;
  }
  if (check) {
    std::fputs(framescope::config::ToToml(*config).c_str(), stdout);
    return 0;
  }
  if (models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }

  // Signals are read from a signalfd by this thread only; every thread the
  // pipeline starts inherits the blocked mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  framescope::UniqueFd sfd(::signalfd(-1, &signals, SFD_CLOEXEC));
  if (!sfd.valid()) {
    Log(kErr, "signalfd: %s", std::strerror(errno));
    return 1;
  }

  auto pipeline = framescope::daemon::Pipeline::Create(*config, models_dir);
  if (!pipeline.ok()) {
    Log(kErr, "%s", pipeline.status().message().c_str());
    return 1;
  }
  for (const std::string& note : (*pipeline)->reconcile_report().notes)
    Log(kWarning, "store: %s", note.c_str());
  auto uplink = StartUplink(*config, **pipeline);
  if (!uplink.ok()) {
    Log(kErr, "%s", uplink.status().message().c_str());
    return 1;
  }
  Log(kNotice, "started: %s, store %s, policy %s at rate %g, %zu frame slots, oracle %s",
      config->camera.source.c_str(), config->store.dir.c_str(), config->selection.policy.c_str(),
      config->selection.rate, (*pipeline)->pool_slots(),
      config->oracle.url.empty() ? "none (frames stay pending)" : config->oracle.url.c_str());
  (*pipeline)->Start();
  if (*uplink) (*uplink)->Start();

  int signals_seen = 0;
  bool draining = false;
  while (true) {
    if ((*pipeline)->Finished() && !draining) {
      // The source ended (at_end = "exit"): upload what is pending, then exit.
      if (!*uplink || signals_seen > 0) break;
      draining = true;
      Log(kNotice, "camera source ended: uploading what is pending (at most %lld ms)",
          static_cast<long long>(config->oracle.drain_timeout_ms));
      (*uplink)->Drain(std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(config->oracle.drain_timeout_ms));
    }
    if (*uplink && (*uplink)->Finished()) {
      if (draining || signals_seen > 0) break;
      // The uplink thread ended on its own: the store failed under it.
      Log(kErr, "uplink stopped: %s; stopping", (*uplink)->error().message().c_str());
      (*pipeline)->RequestStop();
      ++signals_seen;
    }
    if (signals_seen > 0 && (*pipeline)->Finished() && (!*uplink || (*uplink)->Finished())) break;
    pollfd p{sfd.get(), POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    signalfd_siginfo info;
    if (::read(sfd.get(), &info, sizeof info) != sizeof info) continue;
    if (info.ssi_signo == SIGHUP) {
      Log(kWarning, "SIGHUP: reloading is not supported yet; restart to apply a new config");
      continue;
    }
    if (++signals_seen == 1) {
      Log(kNotice, "%s: stopping the camera, draining",
          strsignal(static_cast<int>(info.ssi_signo)));
      (*pipeline)->RequestStop();
      // An upload in flight is cancelled; its frames stay pending on disk.
      if (*uplink) (*uplink)->RequestStop();
    } else {
      // Every write of the store is atomic (see store.h): leaving now is as
      // safe as kill -9, and what is in flight was never counted.
      Log(kWarning, "second signal: exiting without draining");
      std::fflush(stdout);
      ::_exit(1);
    }
  }
  (*pipeline)->Join();
  if (*uplink) {
    (*uplink)->RequestStop();
    (*uplink)->Join();
  }
  std::string counters = (*pipeline)->counters().Format();
  if (*uplink) counters += FormatUplinkStats((*uplink)->stats());
  for (char* line = std::strtok(counters.data(), "\n"); line; line = std::strtok(nullptr, "\n"))
    Log(kInfo, "%s", line);
  framescope::Status err = (*pipeline)->error();
  if (err.ok() && *uplink) err = (*uplink)->error();
  Log(err.ok() ? kNotice : kErr, "stopped%s%s", err.ok() ? "" : ": ", err.message().c_str());
  return err.ok() ? 0 : 1;
}
