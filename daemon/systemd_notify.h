// The sd_notify(3) protocol of a Type=notify service (systemd's daemon(7)).
// Every call is a no-op when $NOTIFY_SOCKET is unset (run by hand, tests
// that do not listen), so the daemon calls them unconditionally.
//
// Thread-safety: the main thread only.
#pragma once

#include <chrono>
#include <optional>
#include <string>

namespace framescope::daemon {

class SystemdNotify {
 public:
  // Reads $WATCHDOG_USEC / $WATCHDOG_PID (sd_watchdog_enabled).
  SystemdNotify();

  void Ready();
  // One line, kept current; sent only when it changed.
  void Status(const std::string& line);
  void Watchdog();
  // RELOADING=1 with MONOTONIC_USEC= (needed by systemd >= 253's
  // Type=notify-reload, harmless on 252).
  void Reloading();
  void Stopping();

  // The interval at which WATCHDOG=1 is due (half of WatchdogSec=), if the
  // service manager asked for one.
  std::optional<std::chrono::microseconds> watchdog_interval() const { return watchdog_interval_; }

 private:
  void Send(const std::string& state);
  std::optional<std::chrono::microseconds> watchdog_interval_;
  std::string last_status_;
};

}  // namespace framescope::daemon
