#include "framescope/learning/replay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <set>

namespace framescope::learning {
namespace {

// docs/valuation.md's worked example: p = 4, gamma = 0.7, N_replay = 180 gives
// weights 0.343, 0.49, 0.7, ratios 0.22, 0.32, 0.46 and "about 39, 58, 83".
// Exactly, the shares are 40.27, 57.53, 82.19; largest remainder gives 40,
// 58, 82 (the document's figures come from the ratios rounded to two
// decimals: 0.22 * 180 = 39.6, 0.46 * 180 = 82.8).
TEST(Replay, WorkedExampleOfValuationMd) {
  const double w[3] = {std::pow(0.7, 3), std::pow(0.7, 2), 0.7};
  EXPECT_NEAR(w[0], 0.343, 1e-12);
  EXPECT_NEAR(w[1], 0.49, 1e-12);
  const double sum = w[0] + w[1] + w[2];
  EXPECT_NEAR(w[0] / sum, 0.22, 0.005);
  EXPECT_NEAR(w[1] / sum, 0.32, 0.005);
  EXPECT_NEAR(w[2] / sum, 0.46, 0.005);
  auto counts = ReplayCounts(4, 0.7, 180);
  ASSERT_EQ(counts.size(), 3u);
  EXPECT_EQ(counts, (std::vector<int>{40, 58, 82}));
  const int about[3] = {39, 58, 83};
  for (int i = 0; i < 3; ++i)
    EXPECT_LE(std::abs(counts[static_cast<std::size_t>(i)] - about[i]), 1);
}

TEST(Replay, CountsSumExactlyAndFavourRecentPhases) {
  for (int p = 2; p <= 7; ++p) {
    for (int n : {0, 1, 7, 54, 180, 1001}) {
      auto c = ReplayCounts(p, 0.7, n);
      ASSERT_EQ(c.size(), static_cast<std::size_t>(p - 1));
      EXPECT_EQ(std::accumulate(c.begin(), c.end(), 0), n) << p << " " << n;
      for (std::size_t i = 1; i < c.size(); ++i) EXPECT_LE(c[i - 1], c[i]) << p << " " << n;
    }
  }
  EXPECT_TRUE(ReplayCounts(1, 0.7, 100).empty());
  // gamma 1: equal shares; the odd frame goes to the most recent phase.
  EXPECT_EQ(ReplayCounts(3, 1.0, 5), (std::vector<int>{2, 3}));
}

TEST(Replay, TotalIsThirtyPercentOfTheSet) {
  EXPECT_EQ(ReplayTotal(126, 0.3), 54);
  EXPECT_EQ(ReplayTotal(420, 0.3), 180);
  EXPECT_EQ(ReplayTotal(100, 0.0), 0);
  EXPECT_EQ(ReplayTotal(0, 0.3), 0);
}

TEST(Replay, PicksAtRandomFromTheHighestValued) {
  std::vector<ReplayCandidate> c;
  for (int i = 0; i < 100; ++i) c.push_back({i, static_cast<double>(i)});  // id = value
  std::mt19937_64 rng(7);
  auto a = PickReplay(c, 10, rng);
  ASSERT_EQ(a.size(), 10u);
  std::set<std::int64_t> distinct(a.begin(), a.end());
  EXPECT_EQ(distinct.size(), 10u);
  for (auto id : a) EXPECT_GE(id, 80) << "outside the top 2 x 10";
  auto b = PickReplay(c, 10, rng);
  EXPECT_NE(a, b) << "two draws should differ";
  // Fewer candidates than asked: all of them.
  std::mt19937_64 rng2(1);
  EXPECT_EQ(PickReplay(std::span(c).first(3), 10, rng2).size(), 3u);
}

TEST(Replay, ValidationIsEvenlySpread) {
  auto v = EvenlySpaced(100, 0.2);
  ASSERT_EQ(v.size(), 20u);
  EXPECT_EQ(v.front(), 2u);
  EXPECT_EQ(v[1], 7u);
  EXPECT_EQ(v.back(), 97u);
  EXPECT_TRUE(EvenlySpaced(100, 0).empty());
  EXPECT_EQ(EvenlySpaced(3, 1.0).size(), 3u);
  EXPECT_EQ(EvenlySpaced(4, 0.5), (std::vector<std::size_t>{1, 3}));
}

}  // namespace
}  // namespace framescope::learning
