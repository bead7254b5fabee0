// The daemon's control thread: serves ipc/control_protocol.h on a Unix
// stream socket, one request per line, for framescopectl.
//
// The socket is the one systemd passed (socket activation, sd_listen_fds)
// or `control.socket` (its directory must exist, but for kDefaultDirectory),
// created with mode 0660 (group: the process's group,
// `framescope` under the packaged unit). At most kMaxClients connections at
// once (more wait in the listen backlog); each has a fixed read buffer of
// ipc::kMaxRequestBytes, and is closed after kIdleTimeout without a
// complete request or when a request is too long. A bad request gets an
// error object. Requests are served one per client per turn, so a client
// that sends many waits its turn behind the others. The handler runs on
// this thread and must return within kHandlerBound: the thread beats after
// every request, and the watchdog (service.cpp) expects a beat within
// 10 s.
//
// Thread-safety: Create, Start, Stop on the owning thread; the handler is
// called on the control thread only.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "framescope/base/status.h"
#include "framescope/base/unique_fd.h"
#include "framescope/ipc/control_protocol.h"

namespace framescope::daemon {

class ControlServer {
 public:
  // The answer to one request: a result, or a protocol error.
  struct Reply {
    bool ok = true;
    nlohmann::json result = nlohmann::json::object();
    ipc::ControlError error;
  };
  using Handler = std::function<Reply(const ipc::ControlRequest&)>;

  // The packaged default socket's directory: systemd makes it under the unit
  // (RuntimeDirectory=framescope), Create makes it by hand. Any other
  // socket directory must exist already.
  static constexpr const char* kDefaultDirectory = "/run/framescope";
  static constexpr int kMaxClients = 8;
  static constexpr std::chrono::seconds kIdleTimeout{5};
  static constexpr std::chrono::seconds kHandlerBound{5};

  // Binds (or adopts the socket-activated fd). Errors name the path.
  static Result<std::unique_ptr<ControlServer>> Create(const std::string& path, Handler handler);
  ~ControlServer();

  void Start();
  void Stop();
  const std::string& path() const { return path_; }
  bool socket_activated() const { return activated_; }
  // Watchdog: steady-clock ns of the thread's last loop iteration or
  // request served (at least every 500 ms while idle, and after each
  // request).
  std::int64_t last_beat_ns() const { return beat_ns_.load(std::memory_order_relaxed); }
  std::uint64_t requests_served() const { return served_.load(std::memory_order_relaxed); }
  std::uint64_t requests_refused() const { return refused_.load(std::memory_order_relaxed); }

 private:
  ControlServer(std::string path, UniqueFd listen, bool activated, Handler handler);
  void Loop();

  std::string path_;
  UniqueFd listen_;
  UniqueFd wake_;  // eventfd: Stop wakes the poll
  bool activated_ = false;
  Handler handler_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> beat_ns_{0};
  std::atomic<std::uint64_t> served_{0}, refused_{0};
};

}  // namespace framescope::daemon
