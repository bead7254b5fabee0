// framescoped: the FrameScope daemon (foreground, logs to stderr; a
// Type=notify service under systemd, see service.h).
//   framescoped --config FILE [--models-dir DIR]
//   framescoped --check-config --config FILE     validate the file and the deployment (models,
//                                                credentials, directories), print the effective
//                                                config, exit 0 or 1
//   framescoped --print-schema                   every key: path, default, what it does
#include <signal.h>
#include <sys/signalfd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "deployment_check.h"
#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "log.h"
#include "service.h"

using framescope::daemon::kErr;
using framescope::daemon::Log;

namespace {

int Usage() {
  std::fputs(
      "usage: framescoped --config FILE [--models-dir DIR]\n"
      "       framescoped --check-config --config FILE\n"
      "       framescoped --print-schema\n",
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
    } else if (a == "--print-schema") {
      for (const auto& k : framescope::config::Schema())
        std::printf("%s\t%s\t%s\n", k.path.c_str(), k.default_toml.c_str(), k.doc.c_str());
      return 0;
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
  if (models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }
  if (check) {
    // The file, then whether it can start here (deployment_check.h).
    const auto problems = framescope::daemon::CheckDeployment(*config, models_dir);
    for (const std::string& p : problems) std::fprintf(stderr, "framescoped: %s\n", p.c_str());
    if (!problems.empty()) return 1;
    std::fputs(framescope::config::ToToml(*config).c_str(), stdout);
    return 0;
  }

  // Signals are read from a signalfd by the main thread only; every thread
  // the service starts inherits the blocked mask.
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
  auto service = framescope::daemon::Service::Create(config_path, *config, models_dir);
  if (!service.ok()) {
    Log(kErr, "%s", service.status().message().c_str());
    return 1;
  }
  return (*service)->Run(sfd.get());
}
