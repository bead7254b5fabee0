#include <algorithm>

#include "framescope/valuation/selector.h"

namespace framescope::valuation {
namespace {
constexpr double kNsPerHour = 3600e9;
// A bucket holds five minutes of budget: enough to take a short burst of
// valuable frames, not enough to spend an hour's budget in one scene.
constexpr double kBurstShareOfHour = 5.0 / 60.0;
}  // namespace

Budget::Budget(const config::SelectionConfig& config) {
  if (config.frames_per_hour > 0) {
    frames_.enabled = true;
    frames_.per_ns = static_cast<double>(config.frames_per_hour) / kNsPerHour;
    frames_.capacity =
        std::max(1.0, static_cast<double>(config.frames_per_hour) * kBurstShareOfHour);
    frames_.tokens = frames_.capacity;
  }
  if (config.uplink_bytes_per_hour > 0) {
    bytes_.enabled = true;
    bytes_.per_ns = static_cast<double>(config.uplink_bytes_per_hour) / kNsPerHour;
    bytes_.capacity = static_cast<double>(config.uplink_bytes_per_hour) * kBurstShareOfHour;
    bytes_.tokens = bytes_.capacity;
  }
}

void Budget::Refill(Bucket& b, std::chrono::nanoseconds now) const {
  if (!b.enabled || !started_ || now <= last_) return;
  b.tokens = std::min(b.capacity, b.tokens + b.per_ns * static_cast<double>((now - last_).count()));
}

bool Budget::Allows(std::chrono::nanoseconds now, std::uint64_t bytes) {
  Refill(frames_, now);
  Refill(bytes_, now);
  if (!started_ || now > last_) last_ = now;
  started_ = true;
  if (frames_.enabled && frames_.tokens < 1.0) return false;
  if (bytes_.enabled && bytes_.tokens < static_cast<double>(bytes)) return false;
  return true;
}

std::size_t Budget::Grantable(std::chrono::nanoseconds now, std::chrono::nanoseconds span,
                              std::uint64_t bytes) const {
  // Bounded by the largest count a bucket could ever hold, so the casts
  // below never see an out-of-range double.
  double grant = 1e9;
  const auto end = now + std::max(span, std::chrono::nanoseconds{0});
  auto tokens_at_end = [&](Bucket b) {
    Refill(b, end);
    return b.tokens;
  };
  if (frames_.enabled) grant = std::min(grant, tokens_at_end(frames_));
  if (bytes_.enabled && bytes > 0)
    grant = std::min(grant, tokens_at_end(bytes_) / static_cast<double>(bytes));
  return grant <= 0 ? 0 : static_cast<std::size_t>(grant);
}

void Budget::Charge(std::uint64_t bytes) {
  if (frames_.enabled) frames_.tokens -= 1.0;
  if (bytes_.enabled) bytes_.tokens -= static_cast<double>(bytes);
}

void Budget::ChargeBytes(std::uint64_t bytes) {
  if (bytes_.enabled) bytes_.tokens -= static_cast<double>(bytes);
}

}  // namespace framescope::valuation
