// The uplink's failure policy as a pure state machine (uplink.h, "Failure
// handling"): no clock, no I/O, no threads, so every transition has a test
// (tests/oracle/breaker_test.cpp).
//
//   kOk --transient failure--> kBackingOff --open_after failures in a row--> kOpen
//   any state --a batch labelled--> kOk
//
// With the circuit open the uplink probes the oracle's health before it
// posts a batch; a failed probe counts as a failure and keeps it open, a
// good one lets one batch try (its outcome decides). The wait before the
// next attempt is an exponential back-off with full jitter over [cap/2,
// cap], cap = initial_ms * 2^(failures in a row) up to max_ms, or the server's
// Retry-After when that is longer (up to ten minutes: a longer one is more
// likely a misconfigured proxy than a plan).
//
// Thread-safety: a plain value, owned by the uplink thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string_view>

namespace framescope::oracle {

enum class CircuitState : int { kOk, kBackingOff, kOpen };

// "ok", "backing_off", "circuit_open": the metric's label values.
std::string_view CircuitStateLabel(CircuitState state);
// "ok", "backing off", "circuit open": framescopectl's words.
std::string_view CircuitStateWords(CircuitState state);

struct BackoffPolicy {
  std::int64_t initial_ms = 500;
  std::int64_t max_ms = 60000;
  static constexpr std::int64_t kMaxRetryAfterMs = 600000;
};

class CircuitBreaker {
 public:
  // REQUIRES: open_after_failures >= 1; policy.initial_ms >= 1,
  // policy.max_ms >= policy.initial_ms (config/'s schema checks both).
  CircuitBreaker(int open_after_failures, BackoffPolicy policy, std::uint64_t jitter_seed);

  CircuitState state() const { return state_; }
  int failures_in_row() const { return failures_in_row_; }
  // Whether the next attempt must be a health probe.
  bool probe_first() const { return state_ == CircuitState::kOpen; }

  // A batch or a probe failed transiently; `retry_after_s` is the server's
  // Retry-After, if it sent one. Returns the wait before the next attempt.
  std::chrono::milliseconds Failure(std::optional<std::int64_t> retry_after_s);
  // A batch went through: back to kOk. Returns the failures in a row this
  // ends (0: there were none).
  int Success();

 private:
  int open_after_;
  BackoffPolicy policy_;
  std::uint64_t rng_;  // xorshift64 state: jitter only, no need for more
  CircuitState state_ = CircuitState::kOk;
  int failures_in_row_ = 0;
};

}  // namespace framescope::oracle
