#include "connection_deadlines.h"

#include <sys/socket.h>

namespace framescope::oracle {

ConnectionDeadlines::ConnectionDeadlines(std::chrono::seconds header_timeout,
                                         std::chrono::seconds body_timeout, int sweep_ms)
    : header_timeout_(header_timeout),
      body_timeout_(body_timeout),
      sweep_(sweep_ms),
      sweeper_([this] { Sweep(); }) {}

ConnectionDeadlines::~ConnectionDeadlines() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  sweeper_.join();
}

void ConnectionDeadlines::Opened(const void* key, int fd) {
  std::lock_guard lock(mu_);
  entries_[key] = Entry{fd, Phase::kAwaitingHeaders, Clock::now() + header_timeout_, false};
}

void ConnectionDeadlines::Enter(const void* key, Phase phase) {
  std::lock_guard lock(mu_);
  auto it = entries_.find(key);
  if (it == entries_.end()) return;
  it->second.phase = phase;
  if (phase == Phase::kAwaitingHeaders) it->second.deadline = Clock::now() + header_timeout_;
  if (phase == Phase::kReceivingBody) it->second.deadline = Clock::now() + body_timeout_;
}

void ConnectionDeadlines::Closed(const void* key) {
  std::lock_guard lock(mu_);
  entries_.erase(key);
}

std::size_t ConnectionDeadlines::open() const {
  std::lock_guard lock(mu_);
  return entries_.size();
}
std::uint64_t ConnectionDeadlines::cut_awaiting_headers() const {
  std::lock_guard lock(mu_);
  return cut_headers_;
}
std::uint64_t ConnectionDeadlines::cut_receiving_body() const {
  std::lock_guard lock(mu_);
  return cut_body_;
}

void ConnectionDeadlines::Sweep() {
  std::unique_lock lock(mu_);
  while (!stop_) {
    stop_cv_.wait_for(lock, sweep_, [&] { return stop_; });
    const Clock::time_point now = Clock::now();
    for (auto& [key, e] : entries_) {
      if (e.cut || e.phase == Phase::kAnswering || now < e.deadline) continue;
      // The fd is still this connection's: Closed() has not run (header).
      ::shutdown(e.fd, SHUT_RDWR);
      e.cut = true;
      ++(e.phase == Phase::kAwaitingHeaders ? cut_headers_ : cut_body_);
    }
  }
}

}  // namespace framescope::oracle
