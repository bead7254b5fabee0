// framescoped: the FrameScope daemon (foreground, logs to stderr).
//   framescoped --config FILE [--models-dir DIR]
//   framescoped --check-config --config FILE     validate, print the effective config, exit 0 or 1
#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "log.h"
#include "pipeline.h"

using framescope::daemon::kErr;
using framescope::daemon::kInfo;
using framescope::daemon::kNotice;
using framescope::daemon::kWarning;
using framescope::daemon::Log;

namespace {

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
  Log(kNotice, "started: %s, store %s, policy %s at rate %g, %zu frame slots",
      config->camera.source.c_str(), config->store.dir.c_str(), config->selection.policy.c_str(),
      config->selection.rate, (*pipeline)->pool_slots());
  (*pipeline)->Start();

  int signals_seen = 0;
  while (!(*pipeline)->Finished()) {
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
    } else {
      // Every write of the store is atomic (see store.h): leaving now is as
      // safe as kill -9, and what is in flight was never counted.
      Log(kWarning, "second signal: exiting without draining");
      std::fflush(stdout);
      ::_exit(1);
    }
  }
  (*pipeline)->Join();
  std::string counters = (*pipeline)->counters().Format();
  for (char* line = std::strtok(counters.data(), "\n"); line; line = std::strtok(nullptr, "\n"))
    Log(kInfo, "%s", line);
  framescope::Status err = (*pipeline)->error();
  Log(err.ok() ? kNotice : kErr, "stopped%s%s", err.ok() ? "" : ": ", err.message().c_str());
  return err.ok() ? 0 : 1;
}
