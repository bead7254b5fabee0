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
#include "framescope/base/command_line.h"
#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "framescope/journal/log.h"
#include "service.h"

using framescope::journal::kErr;
using framescope::journal::Log;

int main(int argc, char** argv) {
  std::string config_path, models_dir;
  bool check = false, print_schema = false;
  CLI::App app{
      "framescoped: values every camera frame and keeps the few worth labelling "
      "(framescoped(8))",
      "framescoped"};
  // No ExistingFile check: LoadFile's error names the file and the cause.
  app.add_option("--config", config_path, "the framescope.toml to run (framescope.toml(5))");
  app.add_option("--models-dir", models_dir,
                 "where relative model paths are found (default: $FRAMESCOPE_MODELS_DIR, else "
                 "the installed models)");
  app.add_flag("--check-config", check,
               "validate --config and the deployment (models, credentials, directories), print "
               "the effective config, exit 0 or 1");
  app.add_flag("--print-schema", print_schema, "print every key: path, default, what it does");
  if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
  if (print_schema) {
    for (const auto& k : framescope::config::Schema())
      std::printf("%s\t%s\t%s\n", k.path.c_str(), k.default_toml.c_str(), k.doc.c_str());
    return 0;
  }
  if (config_path.empty()) {
    std::fputs("framescoped: --config is required\nRun with --help for more information.\n",
               stderr);
    return 2;
  }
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
