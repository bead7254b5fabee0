// The oracle's connection deadlines (docs/oracle-protocol.md, "Limits and
// hostile clients"). libmicrohttpd only knows an inactivity timeout, which
// a client dripping one byte at a time resets for ever; this table holds
// each open connection's deadline for its current phase and a sweeper
// thread shuts down the socket of one that is past it, so the event loop
// sees the connection end and frees it.
//
// Why shutdown(2) from another thread is safe: an entry is removed (under
// mu_) by Closed(), which libmicrohttpd calls from its
// MHD_CONNECTION_NOTIFY_CLOSED callback before it closes the socket, so
// while an entry exists its fd is still the connection's own and cannot
// have been reused. shutdown() does not close the fd; the event loop does.
//
// Thread-safety: every member may be called from any thread.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <unordered_map>

namespace framescope::oracle {

class ConnectionDeadlines {
 public:
  using Clock = std::chrono::steady_clock;
  enum class Phase { kAwaitingHeaders, kReceivingBody, kAnswering };

  // Starts the sweeper, which checks every `sweep_ms`.
  ConnectionDeadlines(std::chrono::seconds header_timeout, std::chrono::seconds body_timeout,
                      int sweep_ms = 200);
  ~ConnectionDeadlines();  // stops the sweeper
  ConnectionDeadlines(const ConnectionDeadlines&) = delete;
  ConnectionDeadlines& operator=(const ConnectionDeadlines&) = delete;

  // A connection was accepted: its handshake and first headers are due
  // within header_timeout. `key` identifies it until Closed(key).
  void Opened(const void* key, int fd);
  // Its phase changed: headers in (the body is due), body in (answering:
  // no deadline, the inference queue bounds it), or answered (the next
  // request's headers are due).
  void Enter(const void* key, Phase phase);
  void Closed(const void* key);

  std::size_t open() const;
  std::uint64_t cut_awaiting_headers() const;
  std::uint64_t cut_receiving_body() const;

 private:
  struct Entry {
    int fd = -1;
    Phase phase = Phase::kAwaitingHeaders;
    Clock::time_point deadline;
    bool cut = false;
  };
  void Sweep();

  const Clock::duration header_timeout_, body_timeout_;
  const std::chrono::milliseconds sweep_;
  mutable std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stop_ = false;
  std::unordered_map<const void*, Entry> entries_;  // at most the daemon's connection limit
  std::uint64_t cut_headers_ = 0, cut_body_ = 0;
  std::thread sweeper_;  // last: starts after every member above exists
};

}  // namespace framescope::oracle
