#include "framescope/oracle/breaker.h"

#include <gtest/gtest.h>

#include <set>

namespace framescope::oracle {
namespace {

using std::chrono::milliseconds;

constexpr BackoffPolicy kPolicy{500, 60000};

TEST(CircuitBreaker, OpensAfterTheGivenFailuresInARowAndClosesOnASuccess) {
  CircuitBreaker b(3, kPolicy, 7);
  EXPECT_EQ(b.state(), CircuitState::kOk);
  EXPECT_FALSE(b.probe_first());
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kBackingOff);
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kBackingOff);
  EXPECT_FALSE(b.probe_first());
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kOpen);
  EXPECT_TRUE(b.probe_first());
  // A failed probe keeps it open and counts.
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kOpen);
  EXPECT_EQ(b.failures_in_row(), 4);
  EXPECT_EQ(b.Success(), 4);
  EXPECT_EQ(b.state(), CircuitState::kOk);
  EXPECT_EQ(b.failures_in_row(), 0);
  EXPECT_EQ(b.Success(), 0);  // nothing to end
}

TEST(CircuitBreaker, ASuccessWhileBackingOffStartsTheCountAgain) {
  CircuitBreaker b(2, kPolicy, 7);
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.Success(), 1);
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kBackingOff);  // one in a row, not two
  (void)b.Failure(std::nullopt);
  EXPECT_EQ(b.state(), CircuitState::kOpen);
}

// The n-th failure in a row waits within [cap/2, cap], cap = initial * 2^n
// up to max, with jitter (not one fixed value).
TEST(CircuitBreaker, BackOffDoublesWithJitterUpToTheMaximum) {
  CircuitBreaker b(1000, kPolicy, 42);
  for (int n = 1; n <= 12; ++n) {
    const std::int64_t cap = std::min<std::int64_t>(60000, std::int64_t{500} << n);
    const milliseconds wait = b.Failure(std::nullopt);
    EXPECT_GE(wait.count(), cap / 2) << "failure " << n;
    EXPECT_LE(wait.count(), cap) << "failure " << n;
  }
  std::set<std::int64_t> waits;
  for (int i = 0; i < 20; ++i) waits.insert(b.Failure(std::nullopt).count());
  EXPECT_GT(waits.size(), 10u);  // jittered over [30 s, 60 s]
  for (std::int64_t w : waits) {
    EXPECT_GE(w, 30000);
    EXPECT_LE(w, 60000);
  }
}

TEST(CircuitBreaker, RetryAfterWinsWhenLongerUpToTenMinutes) {
  CircuitBreaker b(5, kPolicy, 1);
  EXPECT_EQ(b.Failure(120).count(), 120000);  // longer than the first back-off
  const auto shorter = b.Failure(0).count();  // shorter: the back-off stands
  EXPECT_GE(shorter, 1000);
  EXPECT_LE(shorter, 2000);
  EXPECT_EQ(b.Failure(86400).count(), BackoffPolicy::kMaxRetryAfterMs);
}

TEST(CircuitBreaker, StatesHaveTheMetricsLabelsAndWords) {
  EXPECT_EQ(CircuitStateLabel(CircuitState::kOk), "ok");
  EXPECT_EQ(CircuitStateLabel(CircuitState::kBackingOff), "backing_off");
  EXPECT_EQ(CircuitStateLabel(CircuitState::kOpen), "circuit_open");
  EXPECT_EQ(CircuitStateWords(CircuitState::kBackingOff), "backing off");
  EXPECT_EQ(CircuitStateWords(CircuitState::kOpen), "circuit open");
}

}  // namespace
}  // namespace framescope::oracle
