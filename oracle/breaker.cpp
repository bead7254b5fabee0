#include "framescope/oracle/breaker.h"

#include <algorithm>

namespace framescope::oracle {

namespace {

struct StateNames {
  std::string_view label, words;
};
// Indexed by CircuitState.
constexpr StateNames kStateNames[] = {
    {"ok", "ok"}, {"backing_off", "backing off"}, {"circuit_open", "circuit open"}};

const StateNames& NamesOf(CircuitState state) {
  return kStateNames[static_cast<int>(state)];
}

}  // namespace

std::string_view CircuitStateLabel(CircuitState state) {
  return NamesOf(state).label;
}

std::string_view CircuitStateWords(CircuitState state) {
  return NamesOf(state).words;
}

CircuitBreaker::CircuitBreaker(int open_after_failures, BackoffPolicy policy,
                               std::uint64_t jitter_seed)
    : open_after_(std::max(open_after_failures, 1)),
      policy_(policy),
      rng_(jitter_seed ? jitter_seed : 1) {}  // xorshift's state must not be 0

std::chrono::milliseconds CircuitBreaker::Failure(std::optional<std::int64_t> retry_after_s) {
  ++failures_in_row_;
  // The first failure waits up to 2 * initial_ms, each next one twice that.
  const int shift = std::min(failures_in_row_, 20);
  if (failures_in_row_ >= open_after_)
    state_ = CircuitState::kOpen;
  else if (state_ == CircuitState::kOk)
    state_ = CircuitState::kBackingOff;
  const std::int64_t cap = std::min<std::int64_t>(policy_.max_ms, policy_.initial_ms << shift);
  rng_ ^= rng_ << 13;
  rng_ ^= rng_ >> 7;
  rng_ ^= rng_ << 17;
  // Full jitter over [cap/2, cap]: spreads a fleet's retries, keeps a floor.
  std::int64_t wait =
      cap / 2 + static_cast<std::int64_t>(rng_ % static_cast<std::uint64_t>(cap / 2 + 1));
  if (retry_after_s)
    wait = std::max(wait, std::min(*retry_after_s * 1000, BackoffPolicy::kMaxRetryAfterMs));
  return std::chrono::milliseconds(wait);
}

int CircuitBreaker::Success() {
  const int ended = failures_in_row_;
  failures_in_row_ = 0;
  state_ = CircuitState::kOk;
  return ended;
}

}  // namespace framescope::oracle
