#include "systemd_notify.h"

#include <systemd/sd-daemon.h>
#include <time.h>

#include <cstdint>

#include "framescope/journal/log.h"

namespace framescope::daemon {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs

SystemdNotify::SystemdNotify() {
  std::uint64_t usec = 0;
  // unset_environment = 0: child processes (the trainer, later) must not
  // inherit it either way; they are started with a clean environment.
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0)
    watchdog_interval_ = std::chrono::microseconds(usec / 2);
}

void SystemdNotify::Send(const std::string& state) {
  const int rc = sd_notify(0, state.c_str());
  if (rc < 0) Log(kWarning, "sd_notify(%s): error %d", state.substr(0, 16).c_str(), -rc);
}

void SystemdNotify::Ready() {
  Send("READY=1");
}

void SystemdNotify::Status(const std::string& line) {
  if (line == last_status_) return;
  last_status_ = line;
  Send("STATUS=" + line);
}

void SystemdNotify::Watchdog() {
  Send("WATCHDOG=1");
}

void SystemdNotify::Reloading() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  const auto usec = static_cast<std::uint64_t>(ts.tv_sec) * 1000000u +
                    static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
  Send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec));
}

void SystemdNotify::Stopping() {
  Send("STOPPING=1");
}

}  // namespace framescope::daemon
