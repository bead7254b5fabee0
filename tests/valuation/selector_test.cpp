#include "framescope/valuation/selector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

namespace framescope::valuation {
namespace {

// The tests below that offer no kernel features are about block-topk's
// picks by value, so they name diversity = "gap"; the default, "logdet",
// needs features and has its own tests (LogDet below).
config::SelectionConfig Policy(std::string_view name, double rate) {
  config::SelectionConfig c;
  c.diversity = config::Diversity::kGap;
  const auto policy = config::ParseChoice<config::Policy>(name);
  EXPECT_TRUE(policy.has_value()) << "no policy '" << name << "'";
  c.policy = policy.value_or(config::Policy::kBlockTopk);
  c.rate = rate;
  return c;
}

// Offers `values` at 10 fps; returns seq -> selected, checking that every
// frame is decided exactly once.
std::map<std::uint64_t, bool> Decide(Selector& s, const std::vector<double>& values,
                                     const std::vector<std::uint64_t>& bytes = {}) {
  std::map<std::uint64_t, bool> decided;
  std::vector<Decision> out;
  auto take = [&] {
    for (const auto& d : out)
      EXPECT_TRUE(decided.emplace(d.seq, d.selected).second) << "decided twice: " << d.seq;
    out.clear();
  };
  for (std::size_t i = 0; i < values.size(); ++i) {
    Candidate c{i, values[i], std::chrono::milliseconds(100 * i), bytes.empty() ? 0 : bytes[i],
                true};
    s.Offer(c, out);
    EXPECT_LE(out.size(), s.max_decisions_per_call());
    take();
  }
  s.Flush(out);
  take();
  EXPECT_EQ(decided.size(), values.size());
  return decided;
}

std::vector<double> Random(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::vector<double> v(n);
  for (auto& x : v) x = g(rng);
  return v;
}

// The selected frames, in frame order.
std::vector<std::uint64_t> Picks(const std::map<std::uint64_t, bool>& d) {
  std::vector<std::uint64_t> picks;
  for (const auto& [seq, selected] : d)
    if (selected) picks.push_back(seq);
  return picks;
}

std::size_t Count(const std::map<std::uint64_t, bool>& d) {
  return static_cast<std::size_t>(
      std::count_if(d.begin(), d.end(), [](auto& p) { return p.second; }));
}

TEST(BlockTopK, SelectsExactlyTheBestOfEachBlock) {
  auto c = Policy("block-topk", 0.1);
  c.block_frames = 100;
  c.min_gap_frames = 0;  // plain top-k
  auto s = MakeSelector(c);
  ASSERT_TRUE(s.ok());
  auto values = Random(1000, 1);
  auto d = Decide(**s, values);
  for (std::size_t b = 0; b < 10; ++b) {
    std::vector<double> block(values.begin() + static_cast<long>(100 * b),
                              values.begin() + static_cast<long>(100 * b + 100));
    std::sort(block.rbegin(), block.rend());
    double cut = block[9];
    std::size_t chosen = 0;
    for (std::size_t i = 100 * b; i < 100 * b + 100; ++i) {
      EXPECT_EQ(d[i], values[i] >= cut) << i;
      chosen += d[i];
    }
    EXPECT_EQ(chosen, 10u);
  }
}

// Temporal suppression: a smooth value peaks over a run of frames; plain
// top-k takes the whole run, min_gap_frames spreads the picks.
TEST(BlockTopK, NoTwoPicksWithinTheGapWhenTheBlockHasRoom) {
  std::vector<double> values(100);
  for (std::size_t i = 0; i < values.size(); ++i)
    values[i] = -std::abs(static_cast<double>(i) - 40.0);  // one peak at frame 40
  for (std::int64_t gap : {0, 1, 2, 4}) {
    auto c = Policy("block-topk", 0.1);
    c.block_frames = 100;
    c.min_gap_frames = gap;
    auto s = MakeSelector(c);
    ASSERT_TRUE(s.ok());
    auto d = Decide(**s, values);
    const auto picks = Picks(d);
    ASSERT_EQ(picks.size(), 10u) << "gap " << gap;
    for (std::size_t k = 1; k < picks.size(); ++k)
      EXPECT_GT(picks[k] - picks[k - 1], static_cast<std::uint64_t>(gap)) << "gap " << gap;
    // Still the best frames the gap allows: the peak and its nearest spacing.
    EXPECT_TRUE(d[40]) << "gap " << gap;
    const std::uint64_t step = static_cast<std::uint64_t>(gap) + 1;
    EXPECT_TRUE(d[40 + 2 * step] && d[40 - 2 * step]) << "gap " << gap;
  }
}

// A high rate leaves less room: at 50% the gap is at most 1 (every other
// frame), whatever min_gap_frames says, so the picks still spread.
TEST(BlockTopK, TheGapShrinksToWhatTheRateLeavesRoomFor) {
  std::vector<double> values(20);
  for (std::size_t i = 0; i < values.size(); ++i)
    values[i] = -std::abs(static_cast<double>(i) - 9.0);
  auto c = Policy("block-topk", 0.5);
  c.block_frames = 20;
  c.min_gap_frames = 2;
  auto s = MakeSelector(c);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(Picks(Decide(**s, values)),
            (std::vector<std::uint64_t>{1, 3, 5, 7, 9, 11, 13, 15, 17, 19}));
}

TEST(BlockTopK, AShortBlockWithTooFewFramesApartStillTakesItsCount) {
  auto c = Policy("block-topk", 0.5);
  c.block_frames = 10;
  c.min_gap_frames = 4;  // 10 frames hold at most 2 picks 5 apart; the count is 5
  auto s = MakeSelector(c);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(Count(Decide(**s, Random(10, 4))), 5u);
}

// The picks of a block depend on its frames' values, not on the order they
// were offered in (ties go to the earlier frame, whatever the order).
TEST(BlockTopK, ShufflingABlockLeavesItsPicksUnchanged) {
  for (std::int64_t gap : {0, 2}) {
    auto c = Policy("block-topk", 0.1);
    c.block_frames = 300;
    c.min_gap_frames = gap;
    auto values = Random(300, 5);
    for (std::size_t i = 0; i < values.size(); i += 7) values[i] = 1.5;  // ties
    auto picks = [&](const std::vector<std::size_t>& order) {
      auto s = MakeSelector(c);
      std::vector<Decision> out;
      std::map<std::uint64_t, bool> d;
      for (std::size_t i : order) {
        (*s)->Offer({i, values[i], std::chrono::milliseconds(0), 0, true}, out);
        for (const auto& x : out) d[x.seq] = x.selected;
        out.clear();
      }
      (*s)->Flush(out);
      for (const auto& x : out) d[x.seq] = x.selected;
      return d;
    };
    std::vector<std::size_t> order(values.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    const auto in_order = picks(order);
    EXPECT_EQ(Count(in_order), 30u);
    std::mt19937_64 rng(9);
    for (int trial = 0; trial < 5; ++trial) {
      std::shuffle(order.begin(), order.end(), rng);
      EXPECT_EQ(picks(order), in_order) << "gap " << gap << ", shuffle " << trial;
    }
  }
}

// ---- diversity = "logdet"

// Unit features of width 40: frame i points along axis group_of[i], with
// Gaussian noise of sd `noise` in every dimension.
std::vector<std::vector<double>> GroupFeatures(const std::vector<int>& group_of, double noise,
                                               std::uint64_t seed) {
  constexpr std::size_t kDim = 40;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::vector<std::vector<double>> f;
  for (int group : group_of) {
    std::vector<double> v(kDim, 0.0);
    v[static_cast<std::size_t>(group) % kDim] = 1.0;
    for (double& x : v) x += noise * g(rng);
    double n = 0;
    for (double x : v) n += x * x;
    for (double& x : v) x /= std::sqrt(n);
    f.push_back(v);
  }
  return f;
}

// Offers frames in `order` with their values and features; seq -> selected.
std::map<std::uint64_t, bool> DecideWithFeatures(const config::SelectionConfig& c,
                                                 const std::vector<double>& values,
                                                 const std::vector<std::vector<double>>& features,
                                                 std::vector<std::size_t> order = {},
                                                 const std::vector<int>& objects = {},
                                                 const std::vector<int>& changes = {}) {
  if (order.empty())
    for (std::size_t i = 0; i < values.size(); ++i) order.push_back(i);
  auto s = MakeSelector(c, features.at(0).size());
  EXPECT_TRUE(s.ok()) << s.status().message();
  std::map<std::uint64_t, bool> d;
  std::vector<Decision> out;
  for (std::size_t i : order) {
    Candidate cand{i, values[i], std::chrono::milliseconds(0), 0, true};
    cand.feature = features[i];
    if (!objects.empty()) cand.objects = objects[i];
    if (!changes.empty()) cand.object_changes = changes[i];
    (*s)->Offer(cand, out);
    for (const auto& x : out) EXPECT_TRUE(d.emplace(x.seq, x.selected).second) << x.seq;
    out.clear();
  }
  (*s)->Flush(out);
  for (const auto& x : out) EXPECT_TRUE(d.emplace(x.seq, x.selected).second) << x.seq;
  EXPECT_EQ(d.size(), values.size());
  return d;
}

config::SelectionConfig LogDet(double rate, std::int64_t block, std::int64_t gap) {
  auto c = Policy("block-topk", rate);
  c.block_frames = block;
  c.min_gap_frames = gap;
  c.diversity = config::Diversity::kLogdet;
  return c;
}

// The five best frames look alike; the sixth best looks like nothing else.
// By value the block takes two of the look-alikes; logdet takes the best
// look-alike and the odd one out, at any value weight.
TEST(BlockTopK, LogDetTakesTheOddOneOutOverALookAlike) {
  std::vector<double> values(40, 0.0);
  std::vector<int> group(40, 2);
  for (int i = 0; i < 5; ++i) values[static_cast<std::size_t>(i)] = 1.0 - 0.01 * i, group[i] = 0;
  values[30] = 0.9;
  group[30] = 1;
  const auto features = GroupFeatures(group, 0.0, 1);
  auto by_value = LogDet(0.05, 40, 0);
  by_value.diversity = config::Diversity::kGap;
  EXPECT_EQ(Picks(DecideWithFeatures(by_value, values, features)),
            (std::vector<std::uint64_t>{0, 1}));
  for (double weight : {0.0, 1.0, 10.0}) {
    auto c = LogDet(0.05, 40, 0);
    c.logdet_value_weight = weight;
    EXPECT_EQ(Picks(DecideWithFeatures(c, values, features)), (std::vector<std::uint64_t>{0, 30}))
        << "weight " << weight;
  }
}

// Features that all look the same add no diversity: the picks are the
// block's best values, as block-topk's.
TEST(BlockTopK, LogDetOnIdenticalFeaturesPicksByValue) {
  auto values = Random(300, 3);
  const auto features = GroupFeatures(std::vector<int>(300, 4), 0.0, 1);
  auto plain = Policy("block-topk", 0.1);
  plain.block_frames = 300;
  plain.min_gap_frames = 0;
  auto top = MakeSelector(plain);
  EXPECT_EQ(Picks(DecideWithFeatures(LogDet(0.1, 300, 0), values, features)),
            Picks(Decide(**top, values)));
}

// The weight trades value against diversity. One kind of frame of three is
// worth more: a high weight picks mostly those, a weight of 0 all three.
TEST(BlockTopK, LogDetValueWeightTradesValueAgainstDiversity) {
  auto values = Random(300, 11);
  std::vector<int> group(300);
  std::mt19937_64 rng(5);
  for (std::size_t i = 0; i < group.size(); ++i) {
    group[i] = static_cast<int>(rng() % 3);
    if (group[i] == 0) values[i] += 1.5;
  }
  const auto features = GroupFeatures(group, 0.05, 2);
  auto summary = [&](double weight) {
    auto c = LogDet(0.1, 300, 2);
    c.logdet_value_weight = weight;
    const auto picks = Picks(DecideWithFeatures(c, values, features));
    EXPECT_EQ(picks.size(), 30u);
    double value = 0, cosine = 0;
    for (std::uint64_t a : picks) {
      value += values[a];
      for (std::uint64_t b : picks) {
        if (a == b) continue;
        double dot = 0;
        for (std::size_t k = 0; k < features[a].size(); ++k) dot += features[a][k] * features[b][k];
        cosine += dot;
      }
    }
    return std::pair{value / 30, cosine / (30 * 29)};
  };
  const auto diverse = summary(0.0), valued = summary(100.0);
  EXPECT_GT(valued.first, diverse.first + 0.1) << "mean value of the picks";
  EXPECT_LT(diverse.second, valued.second - 0.05) << "mean cosine between picks";
}

// A block of 300 with ties and eight kinds of frame, offered in order and
// shuffled five times: `c` (rate 0.1, gap 2) takes 30 picks more than 2
// frames apart, the same in every order.
void ExpectPicksFreeOfArrivalOrderAndGapped(const config::SelectionConfig& c) {
  auto values = Random(300, 5);
  for (std::size_t i = 0; i < values.size(); i += 7) values[i] = 1.5;  // ties
  std::vector<int> group(300);
  for (std::size_t i = 0; i < group.size(); ++i) group[i] = static_cast<int>(i / 40);
  const auto features = GroupFeatures(group, 0.2, 3);
  std::vector<std::size_t> order(values.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const auto in_order = DecideWithFeatures(c, values, features, order);
  const auto picks = Picks(in_order);
  ASSERT_EQ(picks.size(), 30u);
  for (std::size_t i = 1; i < picks.size(); ++i) EXPECT_GT(picks[i] - picks[i - 1], 2u);
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    std::shuffle(order.begin(), order.end(), rng);
    EXPECT_EQ(DecideWithFeatures(c, values, features, order), in_order) << "shuffle " << trial;
  }
}

TEST(BlockTopK, LogDetPicksDoNotDependOnArrivalOrderAndKeepTheGap) {
  ExpectPicksFreeOfArrivalOrderAndGapped(LogDet(0.1, 300, 2));
}

// The head's view in the quality: the block's 30 worst values are the
// frames the head sees most in (objects) or most change in (changes). By
// value alone logdet's pool leaves them all out; a high detector weight
// takes most of its picks from them, still free of arrival order.
TEST(BlockTopK, LogDetDetectorWeightsTakeTheFramesTheHeadSpeaksFor) {
  auto values = Random(300, 13);
  std::vector<std::size_t> by_value(values.size());
  for (std::size_t i = 0; i < by_value.size(); ++i) by_value[i] = i;
  std::sort(by_value.begin(), by_value.end(),
            [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  std::vector<int> busy(300, 1), quiet(300, 1);
  for (std::size_t r = 0; r < 30; ++r) busy[by_value[r]] = 12;
  std::vector<int> group(300);
  for (std::size_t i = 0; i < group.size(); ++i) group[i] = static_cast<int>(i / 40);
  const auto features = GroupFeatures(group, 0.2, 3);
  auto busy_picks = [&](const std::map<std::uint64_t, bool>& d) {
    std::size_t n = 0;
    for (std::uint64_t seq : Picks(d)) n += busy[seq] > 1;
    return n;
  };
  const auto plain = DecideWithFeatures(LogDet(0.1, 300, 2), values, features, {}, busy, busy);
  EXPECT_EQ(busy_picks(plain), 0u);
  for (int signal = 0; signal < 2; ++signal) {
    SCOPED_TRACE(signal == 0 ? "objects" : "changes");
    auto c = LogDet(0.1, 300, 2);
    (signal == 0 ? c.logdet_objects_weight : c.logdet_changes_weight) = 10;
    const auto& objects = signal == 0 ? busy : quiet;
    const auto& changes = signal == 0 ? quiet : busy;
    const auto in_order = DecideWithFeatures(c, values, features, {}, objects, changes);
    EXPECT_EQ(Picks(in_order).size(), 30u);
    EXPECT_GE(busy_picks(in_order), 20u);
    std::vector<std::size_t> order = by_value;  // worst value first
    EXPECT_EQ(DecideWithFeatures(c, values, features, order, objects, changes), in_order);
  }
  // At weight 0, the default, the head's view is not read.
  EXPECT_EQ(DecideWithFeatures(LogDet(0.1, 300, 2), values, features, {}, quiet, quiet), plain);
}

TEST(BlockTopK, LogDetNeedsKernelFeatures) {
  auto s = MakeSelector(LogDet(0.1, 300, 2));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().message(),
            "selection.diversity = \"logdet\": the selector was given no kernel features");
}

// ---- sampling = "softrank"

config::SelectionConfig SoftRank(config::Diversity diversity, double beta, std::int64_t seed) {
  auto c = LogDet(0.1, 300, 2);
  c.diversity = diversity;
  c.sampling = config::Sampling::kSoftRank;
  c.softrank_beta = beta;
  c.seed = seed;
  return c;
}

// Whatever order a block's frames arrive in, its sample is the same: the
// keys come from the ranks and from (seed, seq).
TEST(BlockTopK, SoftRankPicksDoNotDependOnArrivalOrderAndKeepTheGap) {
  for (auto diversity : {config::Diversity::kGap, config::Diversity::kLogdet}) {
    SCOPED_TRACE(config::Name(diversity));
    ExpectPicksFreeOfArrivalOrderAndGapped(SoftRank(diversity, 1.0, 7));
  }
}

// The sample favours the best ranks as sharply as beta says: over many
// seeds, a large beta takes exactly the greedy picks, beta = 1 takes the
// best frame nearly always and reaches well past the best 30, and near 0
// it is as likely to take any frame. Another seed, another sample.
TEST(BlockTopK, SoftRankSamplesTheBlockByRank) {
  const auto values = Random(300, 13);
  std::vector<std::size_t> by_value(values.size());
  for (std::size_t i = 0; i < by_value.size(); ++i) by_value[i] = i;
  std::sort(by_value.begin(), by_value.end(),
            [&](std::size_t a, std::size_t b) { return values[a] > values[b]; });
  std::vector<std::size_t> rank(values.size());
  for (std::size_t r = 0; r < by_value.size(); ++r) rank[by_value[r]] = r;
  const auto features = GroupFeatures(std::vector<int>(300, 0), 0.0, 1);  // not read by gap
  auto greedy = SoftRank(config::Diversity::kGap, 1.0, 1);
  greedy.sampling = config::Sampling::kGreedy;
  greedy.min_gap_frames = 0;
  const auto best = Picks(DecideWithFeatures(greedy, values, features));
  // Over 100 seeds: how often the best frame is taken, and the share of
  // picks among the block's best 30.
  auto summary = [&](double beta) {
    double top1 = 0, top30 = 0;
    std::vector<std::uint64_t> first;
    for (std::int64_t seed = 1; seed <= 100; ++seed) {
      auto c = SoftRank(config::Diversity::kGap, beta, seed);
      c.min_gap_frames = 0;
      const auto picks = Picks(DecideWithFeatures(c, values, features));
      EXPECT_EQ(picks.size(), 30u);
      if (seed == 1) first = picks;
      if (seed == 2) {
        EXPECT_NE(picks, first) << "beta " << beta << ": seeds 1 and 2";
      }
      for (std::uint64_t p : picks) top1 += rank[p] == 0, top30 += rank[p] < 30;
    }
    return std::pair{top1 / 100, top30 / 3000};
  };
  auto sharp = SoftRank(config::Diversity::kGap, 100.0, 3);
  sharp.min_gap_frames = 0;
  EXPECT_EQ(Picks(DecideWithFeatures(sharp, values, features)), best);
  const auto [one_top1, one_top30] = summary(1.0);
  EXPECT_GT(one_top1, 0.9);
  EXPECT_GT(one_top30, 0.3);
  EXPECT_LT(one_top30, 0.8);
  const auto [two_top1, two_top30] = summary(2.0);
  EXPECT_GT(two_top30, one_top30 + 0.1);
  const auto [flat_top1, flat_top30] = summary(0.01);
  EXPECT_LT(flat_top30, 0.2);  // at random: 0.1
  EXPECT_LT(flat_top1, 0.3);
}

// ---- diversity = "strata"

config::SelectionConfig Strata(double rate, std::int64_t block) {
  auto c = Policy("block-topk", rate);
  c.block_frames = block;
  c.diversity = config::Diversity::kStrata;
  return c;
}

// Each of a block's k strata of N / k consecutive frames gives its best
// value, whatever the values elsewhere: here the best frames of the whole
// block all sit in its first stratum, and by value alone (gap 0) the block
// would take only them.
TEST(BlockTopK, StrataTakeTheBestFrameOfEachStratum) {
  auto values = Random(600, 31);
  for (std::size_t i = 0; i < 30; ++i) values[i] += 100.0;  // stratum 0 of block 0
  auto s = MakeSelector(Strata(0.1, 300));
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ((*s)->max_held(), 30u);  // one candidate a stratum
  const auto picks = Picks(Decide(**s, values));
  std::vector<std::uint64_t> expected;
  for (std::size_t stratum = 0; stratum < 60; ++stratum) {
    const auto first = values.begin() + static_cast<std::ptrdiff_t>(stratum * 10);
    expected.push_back(
        static_cast<std::uint64_t>(std::max_element(first, first + 10) - values.begin()));
  }
  EXPECT_EQ(picks, expected);

  auto by_value = Strata(0.1, 300);
  by_value.diversity = config::Diversity::kGap;
  by_value.min_gap_frames = 0;
  auto t = MakeSelector(by_value);
  const auto top = Picks(Decide(**t, values));
  EXPECT_EQ(std::count_if(top.begin(), top.end(), [](std::uint64_t q) { return q < 30; }), 30);
}

// A short last block: its strata are the full block's, so it selects one
// frame in each stratum it reached, its own share.
TEST(BlockTopK, StrataInAShortLastBlockTakeItsShare) {
  auto s = MakeSelector(Strata(0.1, 100));
  const auto picks = Picks(Decide(**s, Random(250, 32)));
  ASSERT_EQ(picks.size(), 25u);  // 10 + 10 + 5
  for (std::size_t i = 0; i < picks.size(); ++i) EXPECT_EQ(picks[i] / 10, i) << "pick " << i;
}

// Under frames_per_hour a block gets as many strata as picks the budget can
// grant: the picks spread over the block instead of crowding its best.
TEST(Budget, StrataUnderABudgetSpreadTheGrantedPicksOverTheBlock) {
  auto c = Strata(0.1, 300);
  c.frames_per_hour = 360;
  auto s = MakeSelector(c);
  const std::size_t n = 300 * 40;
  auto values = Random(n, 33);
  const auto at = [](std::size_t i) { return std::chrono::nanoseconds(i * 1'000'000'000 / 30); };
  std::vector<Decision> out;
  std::map<std::uint64_t, bool> decided;
  for (std::size_t i = 0; i < n; ++i) {
    out.clear();
    (*s)->Offer(Candidate{i, values[i], at(i), 110'000, true}, out);
    for (const auto& d : out) EXPECT_TRUE(decided.emplace(d.seq, d.selected).second);
  }
  out.clear();
  (*s)->Flush(out);
  for (const auto& d : out) EXPECT_TRUE(decided.emplace(d.seq, d.selected).second);
  ASSERT_EQ(decided.size(), n);
  const auto picks = Picks(decided);
  EXPECT_GE(picks.size(), 30u + 37u);  // the burst, then about one a block
  // The first block has 30 tokens and 30 strata: one pick in each 10 frames.
  for (std::size_t i = 0; i < 30; ++i) EXPECT_EQ(picks[i] / 10, i) << "pick " << i;
}

TEST(BlockTopK, AShortLastBlockSelectsItsOwnShare) {
  auto c = Policy("block-topk", 0.1);
  c.block_frames = 100;
  auto s = MakeSelector(c);
  EXPECT_EQ(Count(Decide(**s, Random(250, 2))), 25u);  // 10 + 10 + ceil(0.1 * 50)
}

TEST(BlockTopK, ReproducesTheVtestCountOfTheIssue) {
  auto c = Policy("block-topk", 0.1);  // the default 300-frame blocks
  auto s = MakeSelector(c);
  EXPECT_EQ(Count(Decide(**s, Random(795, 3))), 80u);  // 30 + 30 + ceil(19.5)
}

// The detector baselines rank a block by what the head saw, ignoring the
// value, and select the same share as block-topk.
TEST(DetectorBaselines, DensityTakesTheMostObjectsAndEventTheMostChanges) {
  for (const char* policy : {"density", "event"}) {
    auto c = Policy(policy, 0.2);
    c.block_frames = 10;
    auto s = MakeSelector(c);
    ASSERT_TRUE(s.ok()) << policy;
    std::map<std::uint64_t, bool> decided;
    std::vector<Decision> out;
    for (std::uint64_t i = 0; i < 20; ++i) {
      Candidate cand{i, /*value=*/-static_cast<double>(i), std::chrono::milliseconds(100 * i), 0,
                     true};
      // Frames 3 and 14 are crowded; frames 6 and 17 are where people came and went.
      cand.objects = i == 3 || i == 14 ? 9 : 2;
      cand.object_changes = i == 6 || i == 17 ? 4 : (i == 3 || i == 14 ? 1 : 0);
      (*s)->Offer(cand, out);
    }
    (*s)->Flush(out);
    for (const auto& d : out) decided[d.seq] = d.selected;
    ASSERT_EQ(decided.size(), 20u);
    EXPECT_EQ(Count(decided), 4u) << policy;  // ceil(0.2 * 10) per block
    const bool density = std::string(policy) == "density";
    EXPECT_TRUE(decided[density ? 3 : 6]) << policy;
    EXPECT_TRUE(decided[density ? 14 : 17]) << policy;
    // The second pick of each block: density ties at 2 objects go to the
    // earliest frame (0, 10); event's next is the crowded frame's change.
    EXPECT_TRUE(decided[density ? 0 : 3]) << policy;
    EXPECT_TRUE(decided[density ? 10 : 14]) << policy;
  }
}

TEST(Selectors, IneligibleFramesAreNeverSelected) {
  for (const char* name : {"block-topk", "threshold", "random", "block-random", "periodic"}) {
    auto s = MakeSelector(Policy(name, 1.0));
    std::vector<Decision> out;
    for (std::uint64_t i = 0; i < 50; ++i) (*s)->Offer({i, 1e9, {}, 0, false}, out);
    (*s)->Flush(out);
    ASSERT_EQ(out.size(), 50u) << name;
    for (const auto& d : out) EXPECT_FALSE(d.selected) << name;
  }
}

// A block whose first 40 frames are unsettled (the scorer's statistics
// still settling) and hold the block's best values by far. block-topk, with
// the gap or logdet, gives the unsettled stretch its share of the picks, the
// best of each of its strata of N / k frames, and the settled stretch the
// rest by value; threshold never takes an unsettled frame; the baselines
// ignore settling.
TEST(Selectors, UnsettledFramesGetTheirStretchsShareByStrata) {
  constexpr std::size_t kFrames = 100, kUnsettled = 40;
  auto values = Random(kFrames, 21);
  for (std::size_t i = 0; i < kUnsettled; ++i) values[i] += 100;
  const auto features = GroupFeatures(std::vector<int>(kFrames, 0), 0.5, 2);
  auto decide = [&](const config::SelectionConfig& c) {
    auto s = MakeSelector(c, features[0].size());
    EXPECT_TRUE(s.ok()) << s.status().message();
    std::map<std::uint64_t, bool> d;
    std::vector<Decision> out;
    auto take = [&] {
      EXPECT_LE(out.size(), (*s)->max_decisions_per_call());
      for (const auto& x : out) EXPECT_TRUE(d.emplace(x.seq, x.selected).second) << x.seq;
      out.clear();
    };
    for (std::size_t i = 0; i < kFrames; ++i) {
      Candidate cand{i, values[i], std::chrono::milliseconds(100 * i), 0, true};
      cand.settled = i >= kUnsettled;
      cand.feature = features[i];
      (*s)->Offer(cand, out);
      take();
    }
    (*s)->Flush(out);
    take();
    EXPECT_EQ(d.size(), kFrames);
    return Picks(d);
  };
  // The best value of each unsettled stratum [10 j, 10 j + 10).
  auto best_in = [&](std::size_t lo, std::size_t hi) {
    return static_cast<std::uint64_t>(std::max_element(values.begin() + lo, values.begin() + hi) -
                                      values.begin());
  };
  for (auto diversity : {config::Diversity::kGap, config::Diversity::kLogdet}) {
    auto c = Policy("block-topk", 0.1);
    c.block_frames = 100;
    c.diversity = diversity;
    const auto picks = decide(c);
    ASSERT_EQ(picks.size(), 10u) << config::Name(diversity);
    for (std::size_t j = 0; j < 4; ++j)
      EXPECT_EQ(picks[j], best_in(10 * j, 10 * j + 10)) << config::Name(diversity) << " " << j;
    for (std::size_t j = 4; j < 10; ++j) EXPECT_GE(picks[j], kUnsettled) << config::Name(diversity);
  }
  // 70 picks of a block of 100: strata of 10 / 7 frames, 28 of them in the
  // unsettled 40 frames; the other 42 picks from the 60 settled frames.
  auto most = Policy("block-topk", 0.7);
  most.block_frames = 100;
  const auto taken = decide(most);
  ASSERT_EQ(taken.size(), 70u);
  EXPECT_EQ(std::count_if(taken.begin(), taken.end(), [&](auto seq) { return seq < kUnsettled; }),
            28);
  for (auto seq : decide(Policy("threshold", 0.2))) EXPECT_GE(seq, kUnsettled);
  // periodic takes frame 0 whatever its value's state.
  EXPECT_EQ(decide(Policy("periodic", 0.1)).front(), 0u);
}

TEST(Threshold, KeepsTheRateAndPrefersHighValues) {
  auto s = MakeSelector(Policy("threshold", 0.1));
  auto values = Random(20000, 4);
  auto d = Decide(**s, values);
  double share = static_cast<double>(Count(d)) / 20000;
  EXPECT_GT(share, 0.07);
  EXPECT_LE(share, 0.105);
  double mean_sel = 0, n = 0;
  for (auto& [seq, sel] : d)
    if (sel) {
      mean_sel += values[seq];
      ++n;
    }
  EXPECT_GT(mean_sel / n, 1.2);  // the top decile of N(0,1) averages about 1.75
}

TEST(RandomPolicy, KeepsTheRateAndIsReproducible) {
  auto a = MakeSelector(Policy("random", 0.2));
  auto b = MakeSelector(Policy("random", 0.2));
  auto values = Random(20000, 5);
  auto da = Decide(**a, values), db = Decide(**b, values);
  EXPECT_EQ(da, db);
  double share = static_cast<double>(Count(da)) / 20000;
  EXPECT_NEAR(share, 0.2, 0.015);
}

TEST(BlockRandom, SelectsBlockTopKsCountAtRandomAndReproducibly) {
  auto c = Policy("block-random", 0.05);
  c.block_frames = 100;
  auto a = MakeSelector(c), b = MakeSelector(c);
  const auto values = Random(1050, 8);  // ten blocks and a short one of 50
  const auto da = Decide(**a, values), db = Decide(**b, values);
  EXPECT_EQ(da, db);
  // Exactly ceil(0.05 * 100) = 5 a block, and ceil(0.05 * 50) = 3 in the last.
  for (std::uint64_t block = 0; block <= 10; ++block) {
    std::size_t n = 0;
    for (const auto& [seq, sel] : da) n += sel && seq / 100 == block;
    EXPECT_EQ(n, block < 10 ? 5u : 3u) << "block " << block;
  }
  // Not by value: the picks are not the block's top values.
  auto top = MakeSelector([&] {
    auto t = c;
    t.policy = config::Policy::kBlockTopk;
    return t;
  }());
  EXPECT_NE(Decide(**top, values), da);
  c.seed = 2;
  auto other = MakeSelector(c);
  EXPECT_NE(Decide(**other, values), da);
}

TEST(Periodic, SelectsEveryKthFrame) {
  auto s = MakeSelector(Policy("periodic", 0.25));
  auto d = Decide(**s, Random(40, 6));
  for (auto& [seq, sel] : d) EXPECT_EQ(sel, seq % 4 == 0) << seq;
}

TEST(Periodic, KeepsAnyRateExactly) {
  auto s = MakeSelector(Policy("periodic", 0.3));
  auto d = Decide(**s, Random(100, 6));
  EXPECT_EQ(Count(d), 30u);  // not 34 (every 3rd) or 25 (every 4th)
  EXPECT_TRUE(d[0] && d[4] && d[7] && d[10]);
  EXPECT_FALSE(d[1] || d[3] || d[5]);
}

TEST(Budget, FramesPerHourCapsAnyPolicy) {
  auto c = Policy("random", 1.0);
  c.frames_per_hour = 3600;  // one a second; frames come at 10 a second
  auto s = MakeSelector(c);
  auto d = Decide(**s, Random(6000, 7));  // ten minutes of stream
  std::size_t n = Count(d);
  EXPECT_GE(n, 600u);         // the refill
  EXPECT_LE(n, 600u + 301u);  // plus at most the five-minute burst
}

TEST(Budget, UplinkBytesPerHourCountsJpegBytes) {
  auto c = Policy("periodic", 1.0);
  c.uplink_bytes_per_hour = 36'000'000;  // 10 kB/s; frames of 50 kB at 10 fps
  auto s = MakeSelector(c);
  auto d = Decide(**s, Random(6000, 8), std::vector<std::uint64_t>(6000, 50'000));
  std::size_t n = Count(d);
  EXPECT_GE(n, 120u);        // 600 s * 10 kB/s / 50 kB
  EXPECT_LE(n, 120u + 61u);  // plus the burst of 3 MB
}

TEST(Budget, BytesTheUplinkSentBeyondTheJpegsAreChargedToo) {
  auto c = Policy("periodic", 1.0);
  c.uplink_bytes_per_hour = 36'000'000;
  auto plain = MakeSelector(c);
  auto charged = MakeSelector(c);
  // The uplink reports 2 MB of request overhead and retries: two thirds of
  // the 3 MB burst is gone before the first frame.
  (*charged)->ChargeUplinkBytes(2'000'000);
  const std::vector<std::uint64_t> bytes(600, 50'000);
  const std::size_t n_plain = Count(Decide(**plain, Random(600, 9), bytes));
  const std::size_t n_charged = Count(Decide(**charged, Random(600, 9), bytes));
  EXPECT_EQ(n_plain - n_charged, 40u);  // 2 MB / 50 kB
}

// Under a budget, block-topk holds only what the budget can grant (a 30 fps
// camera at rate 0.1 with frames_per_hour = 360 once JPEG-encoded about 85%
// of its frames to hold 150 candidates a block for one pick). The picks are
// the same as a reference that ranks each whole block best first and lets
// the same budget grant picks in that order: the best frames of the block.
TEST(Budget, BlockTopKHoldsOnlyWhatTheBudgetCanGrantAndPicksTheSame) {
  auto c = Policy("block-topk", 0.1);
  c.block_frames = 300;
  c.min_gap_frames = 0;
  c.frames_per_hour = 360;
  auto s = MakeSelector(c);
  const std::size_t n = 300 * 40;  // 40 blocks, 400 s of a 30 fps stream
  const auto values = Random(n, 21);
  const auto at = [](std::size_t i) { return std::chrono::nanoseconds(i * 1'000'000'000 / 30); };
  std::vector<Decision> out;
  std::map<std::uint64_t, bool> decided;
  std::size_t held = 0, most_held_after_first_block = 0;
  for (std::size_t i = 0; i < n; ++i) {
    out.clear();
    (*s)->Offer(Candidate{i, values[i], at(i), 110'000, true}, out);
    held += 1;
    held -= out.size();
    for (const auto& d : out) decided[d.seq] = d.selected;
    if (i >= 300) most_held_after_first_block = std::max(most_held_after_first_block, held);
  }
  out.clear();
  (*s)->Flush(out);
  for (const auto& d : out) decided[d.seq] = d.selected;
  ASSERT_EQ(decided.size(), n);
  // The bucket starts with 30 tokens (five minutes), then refills one per
  // 10 s block: from the second block on, a block holds a handful, not 30.
  EXPECT_LE(most_held_after_first_block, 5u);

  Budget reference(c);
  std::map<std::uint64_t, bool> expected;
  for (std::size_t b = 0; b < n / 300; ++b) {
    std::vector<std::size_t> block(300);
    for (std::size_t k = 0; k < 300; ++k) block[k] = b * 300 + k;
    std::sort(block.begin(), block.end(), [&](std::size_t x, std::size_t y) {
      return values[x] != values[y] ? values[x] > values[y] : x < y;
    });
    for (std::size_t k = 0; k < 300; ++k) {
      bool pick = false;
      if (k < 30 && reference.Allows(at(b * 300 + 299), 110'000)) {
        reference.Charge(110'000);
        pick = true;
      }
      expected[block[k]] = pick;
    }
  }
  EXPECT_EQ(Picks(decided), Picks(expected));
  EXPECT_GE(Count(decided), 30u + 37u);  // the burst, then about one a block
}

// config/ parses every policy a file can name; a value no enumerator has
// (a cast gone wrong) is still an error, not a crash.
TEST(MakeSelector, APolicyOutsideTheEnumIsAnError) {
  auto c = Policy("random", 0.1);
  c.policy = static_cast<config::Policy>(99);
  auto s = MakeSelector(c);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().message(),
            "selection.policy: not one of \"block-topk\" | \"threshold\" | \"random\" | "
            "\"block-random\" | \"periodic\" | \"event\" | \"density\"");
}

}  // namespace
}  // namespace framescope::valuation
