#include "framescope/valuation/temporal_scorer.h"

#include <gtest/gtest.h>

#include <random>

#include "reference_formulas.h"

namespace framescope::valuation {
namespace {

using testing::RefMmd;
using testing::RefSegment;

std::vector<Eigen::VectorXd> Walk(std::size_t n, int d, std::uint64_t seed, double jump_p = 0.1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01;
  std::vector<Eigen::VectorXd> x;
  Eigen::VectorXd v(d);
  for (int k = 0; k < d; ++k) v(k) = g(rng);
  for (std::size_t i = 0; i < n; ++i) {
    bool jump = u01(rng) < jump_p;
    for (int k = 0; k < d; ++k) v(k) = jump ? g(rng) : v(k) + 0.1 * g(rng);
    x.push_back(v);
  }
  return x;
}

config::ValuationConfig Params(int w, int s, config::Dynamics dynamics = config::Dynamics::kPaper) {
  config::ValuationConfig c;
  c.window = w;
  c.stride = s;
  c.dynamics = dynamics;
  c.kappa = 1.0;
  c.mu = 1.0;
  c.features = config::FeatureScaling::kRaw;  // the reference formulas work on unit features
  return c;
}

MmdReference NoReference(const config::ValuationConfig& c, std::size_t d) {
  auto mc = c.mmd;
  mc.reservoir = 1 << 16;  // never fills in these tests: FL-MMD stays 0
  return MmdReference::Reservoir(mc, d);
}

std::vector<FrameScore> ScoreAll(const config::ValuationConfig& c,
                                 const std::vector<Eigen::VectorXd>& x, MmdReference ref,
                                 std::vector<std::uint64_t> segments = {}) {
  auto scorer =
      TemporalScorer::Create(c, static_cast<std::size_t>(x[0].size()), std::move(ref), 300);
  EXPECT_TRUE(scorer.ok()) << scorer.status().message();
  std::vector<FrameScore> out;
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::span<const double> f(x[i].data(), static_cast<std::size_t>(x[i].size()));
    std::uint64_t seg = segments.empty() ? 0 : segments[i];
    EXPECT_TRUE(scorer->Push(i, seg, std::chrono::milliseconds(100 * i), f, out).ok());
  }
  scorer->EndSegment(out);
  return out;
}

// 800 frames of width 64 about one point, with noise of 0.1, that move at
// frame 400 by a shift of about 5 sd in every dimension (a change of
// condition as the running statistics see it).
constexpr std::size_t kShiftAt = 400;
constexpr int kShiftWidth = 64;
std::vector<Eigen::VectorXd> StreamWithAShift(std::uint64_t seed) {
  constexpr int kDim = kShiftWidth;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd common = Eigen::VectorXd::Constant(kDim, 10.0), shift(kDim);
  for (int k = 0; k < kDim; ++k) shift(k) = 0.5 * g(rng);
  std::vector<Eigen::VectorXd> x;
  for (std::size_t i = 0; i < 2 * kShiftAt; ++i) {
    Eigen::VectorXd f = common + (i >= kShiftAt ? shift : Eigen::VectorXd::Zero(kDim));
    for (int k = 0; k < kDim; ++k) f(k) += 0.1 * g(rng);
    x.push_back(f);
  }
  return x;
}

// The median of one field of scores [from, to).
double MedianOf(const std::vector<FrameScore>& s, std::size_t from, std::size_t to,
                double FrameScore::*field) {
  std::vector<double> v;
  for (std::size_t i = from; i < to; ++i) v.push_back(s[i].*field);
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

void ExpectRel(double got, double want, double rel, const std::string& what) {
  EXPECT_NEAR(got, want, rel * std::max(1.0, std::abs(want))) << what;
}

TEST(TemporalScorer, IdenticalFramesScoreTheRedundancyBound) {
  auto c = Params(5, 2);
  std::vector<Eigen::VectorXd> x(5, Eigen::Vector3d(1, 2, 3));
  auto out = ScoreAll(c, x, NoReference(c, 3));
  ASSERT_EQ(out.size(), 5u);
  const double t = 4 / 1e-3 + 1 / (5 + 1e-3);  // (w-1)/eps + 1/(w+eps)
  for (const auto& f : out) {
    ExpectRel(f.tntk, t, 1e-9, "tntk");
    EXPECT_NEAR(f.dynamics, 0, 1e-12);
    EXPECT_EQ(f.w_s, 1);
    ExpectRel(f.value, -t, 1e-9, "value = -(kappa TNTK + mu d) with d = 0");
  }
}

TEST(TemporalScorer, OrthogonalFramesScoreWOverOnePlusEps) {
  auto c = Params(5, 2);
  std::vector<Eigen::VectorXd> x;
  for (int i = 0; i < 5; ++i) x.push_back(Eigen::VectorXd::Unit(5, i) * (i + 1));
  auto out = ScoreAll(c, x, NoReference(c, 5));
  ASSERT_EQ(out.size(), 5u);
  for (const auto& f : out) {
    ExpectRel(f.tntk, 5 / 1.001, 1e-12, "tntk");
    EXPECT_NEAR(f.dynamics, 1, 1e-12);  // cos = 0 between neighbours
    EXPECT_NEAR(f.w_s, 1 + 1 / 0.1, 1e-12);
  }
}

TEST(TemporalScorer, AJumpRaisesDynamicsOnlyWhereItHappens) {
  auto c = Params(5, 2);
  Eigen::VectorXd a(2), b(2);
  a << 1, 0;
  b << 0, 1;
  std::vector<Eigen::VectorXd> x = {a, a, a, b, b, b, b};
  auto out = ScoreAll(c, x, NoReference(c, 2));
  ASSERT_EQ(out.size(), 7u);
  for (std::size_t i = 0; i < 7; ++i) {
    double m = i == 2 ? 1.0 : 0.0;
    EXPECT_NEAR(out[i].dynamics, m, 1e-12) << i;
    EXPECT_NEAR(out[i].w_s, i == 2 ? 11.0 : 1.0, 1e-12) << i;
  }
}

TEST(TemporalScorer, MatchesTheFormulasOnRandomStreams) {
  for (config::Dynamics mode : {config::Dynamics::kPaper, config::Dynamics::kValue}) {
    for (auto [w, s] : std::vector<std::pair<int, int>>{{3, 1}, {5, 2}, {5, 5}, {7, 3}, {9, 4}}) {
      auto c = Params(w, s, mode);
      c.beta = 0.05;
      for (std::size_t n : {2u, 4u, 9u, 31u, 64u}) {
        auto x = Walk(n, 6, 100 * n + static_cast<std::uint64_t>(w));
        auto out = ScoreAll(c, x, NoReference(c, 6));
        auto ref = RefSegment(x, c);
        ASSERT_EQ(out.size(), n);
        for (std::size_t i = 0; i < n; ++i) {
          std::string what = std::string(config::Name(mode)) + " w=" + std::to_string(w) +
                             " s=" + std::to_string(s) + " n=" + std::to_string(n) +
                             " i=" + std::to_string(i);
          ASSERT_EQ(out[i].seq, i);
          ExpectRel(out[i].tntk, ref[i].tntk, 1e-9, what + " tntk");
          ExpectRel(out[i].dynamics, ref[i].dynamics, 1e-9, what + " dynamics");
          ExpectRel(out[i].w_s, ref[i].w_s, 1e-9, what + " w_s");
        }
      }
    }
  }
}

TEST(TemporalScorer, ThetaHasNoEffectInPaperModeAndDoesInValueMode) {
  auto x = Walk(200, 8, 7, 0.3);
  for (config::Dynamics mode : {config::Dynamics::kPaper, config::Dynamics::kValue}) {
    auto c1 = Params(5, 2, mode), c2 = Params(5, 2, mode);
    c1.theta = 0.05;
    c2.theta = 0.5;
    auto a = ScoreAll(c1, x, NoReference(c1, 8));
    auto b = ScoreAll(c2, x, NoReference(c2, 8));
    ASSERT_EQ(a.size(), b.size());
    int differ = 0, weighted = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      weighted += a[i].w_s != b[i].w_s;
      if (mode == config::Dynamics::kPaper) {
        ExpectRel(a[i].tntk, b[i].tntk, 1e-14, "paper tntk");
        ExpectRel(a[i].value, b[i].value, 1e-14, "paper value");
      } else {
        differ += std::abs(a[i].tntk - b[i].tntk) > 1e-9 * std::abs(a[i].tntk);
      }
    }
    EXPECT_GT(weighted, 10) << "the streams must have frames above either theta";
    if (mode == config::Dynamics::kValue) {
      EXPECT_GT(differ, 10);
    }
  }
}

TEST(TemporalScorer, ValueCombinesKappaTntkAndMmd) {
  auto c = Params(5, 2);
  c.kappa = 0.25;
  c.mu = -2.0;  // rewards novelty
  auto ref_rows = Walk(40, 6, 11, 1.0);
  std::vector<double> flat;
  for (const auto& r : ref_rows) flat.insert(flat.end(), r.data(), r.data() + r.size());
  auto set = ReferenceSet::FromRows(flat, 6);
  ASSERT_TRUE(set.ok());
  auto ref = MmdReference::FromProfile(c.mmd, *set);
  ASSERT_TRUE(ref.ok());
  auto x = Walk(30, 6, 12);
  auto out = ScoreAll(c, x, std::move(ref).value());
  auto want = RefSegment(x, c);
  for (std::size_t i = 0; i < x.size(); ++i) {
    double d = RefMmd(x[i], ref_rows);
    ASSERT_TRUE(out[i].mmd_ready);
    ExpectRel(out[i].mmd, d, 1e-9, "mmd");
    ExpectRel(out[i].value, -(0.25 * want[i].tntk - 2.0 * d), 1e-9, "value");
  }
}

TEST(TemporalScorer, KappaPerFrameScalesByRunningMeans) {
  auto c = Params(5, 2);
  c.kappa.reset();
  c.kappa_update = config::KappaUpdate::kFrame;  // release 1's per-frame running means
  c.kappa_ewma_alpha = 1.0;                      // the running means are the current frame's values
  auto ref_rows = Walk(20, 4, 5, 1.0);
  std::vector<double> flat;
  for (const auto& r : ref_rows) flat.insert(flat.end(), r.data(), r.data() + r.size());
  auto ref = MmdReference::FromProfile(c.mmd, *ReferenceSet::FromRows(flat, 4));
  auto out = ScoreAll(c, Walk(20, 4, 6), std::move(ref).value());
  for (const auto& f : out) {
    ExpectRel(f.kappa, f.mmd / f.tntk, 1e-12, "kappa = mean(MMD) / mean(TNTK)");
    ExpectRel(f.value, -(f.mmd + f.mmd), 1e-9, "both terms on one scale");
  }
}

TEST(TemporalScorer, ScoresAreFinalWithinWMinusOneFramesAndInOrder) {
  for (auto [w, s] : std::vector<std::pair<int, int>>{{5, 2}, {9, 4}, {3, 1}, {7, 7}}) {
    auto c = Params(w, s);
    auto x = Walk(100, 4, 9);
    auto scorer = TemporalScorer::Create(c, 4, NoReference(c, 4), 300);
    std::vector<FrameScore> out;
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::size_t before = out.size();
      ASSERT_TRUE(scorer->Push(i, 0, {}, {x[i].data(), 4}, out).ok());
      ASSERT_LE(out.size() - before, scorer->max_final_per_call());
      for (std::size_t k = before; k < out.size(); ++k) {
        EXPECT_EQ(out[k].final_at, i);
        EXPECT_LE(i - out[k].seq, static_cast<std::uint64_t>(w - 1)) << "w=" << w << " s=" << s;
        EXPECT_GE(i, out[k].seq + 1);  // needs its successor for M
      }
    }
    scorer->EndSegment(out);
    ASSERT_EQ(out.size(), x.size());
    for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].seq, i);
  }
}

TEST(TemporalScorer, DegenerateFramesAreReportedAndDoNotPoisonTheWindows) {
  auto c = Params(5, 2);
  auto x = Walk(40, 5, 21);
  auto clean = ScoreAll(c, x, NoReference(c, 5));
  std::vector<Eigen::VectorXd> dirty = x;
  Eigen::VectorXd nan_row = Eigen::VectorXd::Constant(5, std::nan(""));
  dirty.insert(dirty.begin() + 17, Eigen::VectorXd::Zero(5));
  dirty.insert(dirty.begin() + 30, nan_row);
  auto out = ScoreAll(c, dirty, NoReference(c, 5));
  ASSERT_EQ(out.size(), dirty.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].seq, i);
    if (i == 17 || i == 30) {
      EXPECT_TRUE(out[i].degenerate);
      continue;
    }
    EXPECT_FALSE(out[i].degenerate);
    ExpectRel(out[i].tntk, clean[k].tntk, 1e-12, "same as without the bad frame");
    ++k;
  }
}

// Each score carries its own frame's kernel feature (the unit feature with
// features = "raw"), valid until the next call, also across degenerate
// frames, a forced segment end (a run of bad frames fills the queue) and
// segment changes, where one call emits many scores.
TEST(TemporalScorer, ScoresCarryTheirOwnFramesKernelFeature) {
  auto c = Params(5, 2);
  const std::size_t d = 6;
  auto x = Walk(120, static_cast<int>(d), 41);
  for (std::size_t i = 50; i < 80; ++i) x[i] = Eigen::VectorXd::Zero(d);  // > 4 w + 8 bad frames
  x[20] = Eigen::VectorXd::Constant(d, std::nan(""));
  auto scorer = TemporalScorer::Create(c, d, NoReference(c, d), 300);
  ASSERT_TRUE(scorer.ok());
  std::vector<FrameScore> out;
  std::size_t checked = 0;
  auto check = [&] {
    for (const FrameScore& f : out) {
      if (f.degenerate) {
        EXPECT_TRUE(f.kernel_feature.empty()) << f.seq;
        continue;
      }
      ASSERT_EQ(f.kernel_feature.size(), d) << f.seq;
      const Eigen::VectorXd unit = x[f.seq].normalized();
      for (std::size_t k = 0; k < d; ++k)
        EXPECT_NEAR(f.kernel_feature[k], unit(static_cast<Eigen::Index>(k)), 1e-12)
            << "frame " << f.seq << ", dimension " << k;
      ++checked;
    }
    out.clear();
  };
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::span<const double> f(x[i].data(), d);
    ASSERT_TRUE(scorer->Push(i, i < 100 ? 0 : 1, std::chrono::milliseconds(100 * i), f, out).ok());
    check();
  }
  scorer->EndSegment(out);
  check();
  EXPECT_EQ(checked, x.size() - 31);
  EXPECT_GE(scorer->counters().forced_segment_ends, 1u);
}

TEST(TemporalScorer, SegmentsAreScoredApartAndShortOnesFormOnePartialWindow) {
  auto c = Params(5, 2);
  auto x = Walk(11, 4, 31);
  std::vector<std::uint64_t> seg = {0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1};
  auto out = ScoreAll(c, x, NoReference(c, 4), seg);
  ASSERT_EQ(out.size(), 11u);
  auto first = RefSegment({x.begin(), x.begin() + 7}, c);
  auto second = RefSegment({x.begin() + 7, x.end()}, c);
  for (int i = 0; i < 7; ++i) ExpectRel(out[i].tntk, first[i].tntk, 1e-9, "segment 0");
  for (int i = 0; i < 4; ++i) ExpectRel(out[7 + i].tntk, second[i].tntk, 1e-9, "segment 1");
  // Four frames < w: one partial window, one T for all of them.
  for (int i = 8; i < 11; ++i) ExpectRel(out[i].tntk, out[7].tntk, 1e-12, "one partial window");
  EXPECT_EQ(out[6].final_at, 6u) << "final at its segment's last frame";
}

TEST(TemporalScorer, RejectsAFeatureOfTheWrongWidth) {
  auto c = Params(5, 2);
  auto scorer = TemporalScorer::Create(c, 4, NoReference(c, 4), 300);
  std::vector<double> f(3, 1.0);
  std::vector<FrameScore> out;
  Status s = scorer->Push(0, 0, {}, f, out);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_EQ(s.message(), "feature of width 3, expected 4");
}

}  // namespace
}  // namespace framescope::valuation

namespace framescope::valuation {
namespace {

// Frames that share one large component, as pooled backbone features do:
// every pair has cosine near 1 and the raw kernel is nearly rank one.
std::vector<Eigen::VectorXd> SharedComponent(std::size_t n, int d, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd common = Eigen::VectorXd::Constant(d, 10.0);
  std::vector<Eigen::VectorXd> x;
  Eigen::VectorXd drift = Eigen::VectorXd::Zero(d);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < d; ++k) drift(k) = 0.7 * drift(k) + 0.3 * g(rng);
    x.push_back(common + drift);
  }
  return x;
}

// The kernel features as docs/valuation-notes.md defines them, computed the
// obvious way: each unit feature centred and scaled by the exact mean and
// population variance of the unit features before it (fewer frames than
// standardise_frames), dimensions below 1e-3 of the mean variance damped.
std::vector<Eigen::VectorXd> RefStandardised(const std::vector<Eigen::VectorXd>& x) {
  std::vector<Eigen::VectorXd> u, z;
  for (const auto& v : x) u.push_back(v / v.norm());
  for (std::size_t i = 0; i < u.size(); ++i) {
    if (i == 0) {
      z.push_back(u[0]);
      continue;
    }
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(u[0].size());
    for (std::size_t j = 0; j < i; ++j) mean += u[j];
    mean /= static_cast<double>(i);
    Eigen::VectorXd var = Eigen::VectorXd::Zero(u[0].size());
    for (std::size_t j = 0; j < i; ++j) var += (u[j] - mean).cwiseAbs2();
    var /= static_cast<double>(i);
    const double floor = 1e-3 * var.mean() + 1e-30;
    Eigen::VectorXd zi = (u[i] - mean).cwiseQuotient((var.array() + floor).sqrt().matrix());
    z.push_back(zi / zi.norm());
  }
  return z;
}

TEST(TemporalScorer, StandardisedFeaturesAreCentredAndScaledByTheFramesBefore) {
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  c.standardise_frames = 1000;  // longer than the stream: exact running statistics
  auto x = SharedComponent(40, 6, 3);
  auto out = ScoreAll(c, x, NoReference(c, 6));
  auto ref_c = c;
  ref_c.features = config::FeatureScaling::kRaw;
  auto ref = RefSegment(RefStandardised(x), ref_c);
  ASSERT_EQ(out.size(), x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    ExpectRel(out[i].tntk, ref[i].tntk, 1e-6, "tntk " + std::to_string(i));
    EXPECT_NEAR(out[i].dynamics, ref[i].dynamics, 1e-9) << i;
  }
}

// The audit's finding: on features with a shared component, raw T sits at
// its ceiling (w - 1) / eps, where eps decides the score; standardised
// features spread it well below.
TEST(TemporalScorer, StandardisedFeaturesTakeTheTraceOffItsCeiling) {
  auto x = SharedComponent(400, 16, 4);
  const double ceiling = 4 / 1e-3;
  auto median_tntk = [&](config::FeatureScaling features) {
    auto c = Params(5, 2);
    c.features = features;
    auto out = ScoreAll(c, x, NoReference(c, 16));
    std::vector<double> t;
    for (std::size_t i = 100; i < out.size(); ++i) t.push_back(out[i].tntk);  // after warm-up
    std::nth_element(t.begin(), t.begin() + static_cast<long>(t.size() / 2), t.end());
    return t[t.size() / 2];
  };
  EXPECT_GT(median_tntk(config::FeatureScaling::kRaw), 0.5 * ceiling);
  EXPECT_LT(median_tntk(config::FeatureScaling::kStandardised), 0.1 * ceiling);
}

// A scene that changes slowly, seen through a little sensor noise, as a
// camera's pooled features are: over a long stretch most of each
// dimension's variance is the slow change, over the first few frames it is
// the noise.
std::vector<Eigen::VectorXd> SlowScene(std::size_t n, int d, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd common = Eigen::VectorXd::Constant(d, 10.0);
  Eigen::VectorXd scene = Eigen::VectorXd::Zero(d);
  std::vector<Eigen::VectorXd> x;
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < d; ++k) scene(k) = 0.99 * scene(k) + 0.14 * g(rng);
    Eigen::VectorXd noisy = common + scene;
    for (int k = 0; k < d; ++k) noisy(k) += 0.05 * g(rng);
    x.push_back(noisy);
  }
  return x;
}

// Settling (docs/valuation-notes.md): a frame is settled once settle_frames
// frames of statistics stand behind every frame of its windows (w - 1
// frames more than settle_frames before it); an unsettled frame's TNTK is
// on a lower scale (statistics of a few frames make any window look
// diverse) and is left out of the next block's kappa.
TEST(TemporalScorer, TheFirstFramesAreUnsettledAndKeptOutOfKappa) {
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  c.settle_frames = 20;
  c.kappa.reset();
  c.kappa_update = config::KappaUpdate::kBlock;
  const std::int64_t block = 100;
  auto x = SlowScene(300, 64, 5);
  auto scorer = TemporalScorer::Create(c, 64, NoReference(c, 64), block);
  ASSERT_TRUE(scorer.ok());
  std::vector<FrameScore> out;
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::span<const double> f(x[i].data(), 64);
    ASSERT_TRUE(scorer->Push(i, 0, std::chrono::milliseconds(100 * i), f, out).ok());
  }
  scorer->EndSegment(out);
  ASSERT_EQ(out.size(), x.size());
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].settled, i >= 24) << i;
  auto median = [](std::vector<double> t) {
    std::nth_element(t.begin(), t.begin() + static_cast<long>(t.size() / 2), t.end());
    return t[t.size() / 2];
  };
  std::vector<double> early, late;
  for (std::size_t i = 0; i < 24; ++i) early.push_back(out[i].tntk);
  for (std::size_t i = 100; i < 300; ++i) late.push_back(out[i].tntk);
  EXPECT_LT(median(early), 0.7 * median(late)) << median(early) << " " << median(late);
  // The second block's kappa: 1 / the mean TNTK of the first block's
  // settled frames (76 of 100), not of all of them.
  double t = 0;
  for (std::size_t i = 24; i < 100; ++i) t += out[i].tntk;
  EXPECT_NEAR(out[100].kappa, 76 / t, 1e-12);
  // Raw features have no statistics to settle; settle_frames = 0 settles at once.
  for (auto [features, settle] :
       {std::pair{config::FeatureScaling::kRaw, std::int64_t{20}},
        std::pair{config::FeatureScaling::kStandardised, std::int64_t{0}}}) {
    auto u = c;
    u.features = features;
    u.settle_frames = settle;
    for (const auto& s : ScoreAll(u, x, NoReference(u, 64))) EXPECT_TRUE(s.settled) << s.seq;
  }
}

// Misfit (docs/valuation-notes.md): after a change of condition the running
// statistics describe the new frames badly, every dimension is off by one
// shift, the windows' kernel features point one way and TNTK is high; the
// misfit says so (about 1 before, far above after), and with
// settle_misfit set such frames are not settled.
TEST(TemporalScorer, MisfitRisesAfterAShiftAndUnsettlesFramesAboveTheBar) {
  const auto x = StreamWithAShift(11);
  constexpr std::size_t kDim = kShiftWidth;
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  c.standardise_frames = 256;
  c.settle_frames = 20;
  const auto off = ScoreAll(c, x, NoReference(c, kDim));
  ASSERT_EQ(off.size(), x.size());
  const double before = MedianOf(off, 200, 400, &FrameScore::misfit);
  EXPECT_GT(before, 0.5);
  EXPECT_LT(before, 1.5);
  EXPECT_GT(MedianOf(off, 400, 420, &FrameScore::misfit), 5 * before);
  EXPECT_GT(MedianOf(off, 400, 420, &FrameScore::tntk),
            2 * MedianOf(off, 200, 400, &FrameScore::tntk));
  for (std::size_t i = 24; i < off.size(); ++i) EXPECT_TRUE(off[i].settled) << i;  // off: 0

  auto on = c;
  on.settle_misfit = 2;
  const auto scored = ScoreAll(on, x, NoReference(on, kDim));
  ASSERT_EQ(scored.size(), x.size());
  std::size_t unsettled_before = 0;
  for (std::size_t i = 24; i < 400; ++i) unsettled_before += !scored[i].settled;
  EXPECT_EQ(unsettled_before, 0u);
  for (std::size_t i = 400; i < 420; ++i) EXPECT_FALSE(scored[i].settled) << i;
  // The value is the same either way: settling only tells the selector.
  for (std::size_t i = 0; i < x.size(); ++i) EXPECT_EQ(scored[i].tntk, off[i].tntk) << i;
  // Raw features have no statistics: misfit 0, settled.
  auto raw = on;
  raw.features = config::FeatureScaling::kRaw;
  for (const auto& s : ScoreAll(raw, x, NoReference(raw, kDim))) {
    EXPECT_EQ(s.misfit, 0) << s.seq;
    EXPECT_TRUE(s.settled) << s.seq;
  }
}

// A faster centre (docs/valuation-notes.md): with centre_frames shorter than
// standardise_frames the mean follows a shift within tens of frames while the
// scale stays, so the misfit and TNTK come back to a settled frame's sooner;
// with centre_frames equal to standardise_frames nothing changes.
TEST(TemporalScorer, AFasterCentreFollowsAShiftThatTheScaleDoesNot) {
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  c.standardise_frames = 256;
  const auto x = StreamWithAShift(12);
  const auto slow = ScoreAll(c, x, NoReference(c, kShiftWidth));
  auto fast_config = c;
  fast_config.centre_frames = 16;
  const auto fast = ScoreAll(fast_config, x, NoReference(fast_config, kShiftWidth));
  auto same_config = c;
  same_config.centre_frames = 256;
  const auto same = ScoreAll(same_config, x, NoReference(same_config, kShiftWidth));
  ASSERT_EQ(slow.size(), x.size());
  ASSERT_EQ(fast.size(), x.size());
  ASSERT_EQ(same.size(), x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(same[i].tntk, slow[i].tntk) << i;
    EXPECT_EQ(same[i].misfit, slow[i].misfit) << i;
  }
  const double before = MedianOf(slow, 200, 400, &FrameScore::misfit);
  // 20 to 60 frames after the shift the slow centre has moved a tenth of
  // the way (measured: misfit 2.3-4.4 times a settled frame's, TNTK 4-6
  // times); the fast one has caught up.
  EXPECT_GT(MedianOf(slow, 420, 460, &FrameScore::misfit), 2 * before);
  EXPECT_LT(MedianOf(fast, 420, 460, &FrameScore::misfit), 1.5 * before);
  EXPECT_GT(MedianOf(slow, 420, 460, &FrameScore::tntk),
            2 * MedianOf(fast, 420, 460, &FrameScore::tntk));
  EXPECT_LT(MedianOf(fast, 420, 460, &FrameScore::tntk),
            1.5 * MedianOf(fast, 200, 400, &FrameScore::tntk));
}

// Statistics across restarts (docs/valuation-notes.md): a scorer given the
// statistics another one gathered scores the next frames as that one does
// (same kernel features, same TNTK) and settled from the first, where a new
// scorer settles again.
TEST(TemporalScorer, RestoredStatisticsScoreAsTheScorerThatGatheredThem) {
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  c.settle_frames = 20;
  auto x = SlowScene(300, 64, 7);
  auto push = [&](TemporalScorer& s, std::size_t from, std::size_t to, std::uint64_t segment,
                  std::vector<FrameScore>& out) {
    for (std::size_t i = from; i < to; ++i) {
      std::span<const double> f(x[i].data(), 64);
      ASSERT_TRUE(s.Push(i, segment, std::chrono::milliseconds(100 * i), f, out).ok());
    }
    s.EndSegment(out);
  };
  auto first = TemporalScorer::Create(c, 64, NoReference(c, 64), 300);
  ASSERT_TRUE(first.ok());
  std::vector<FrameScore> before;
  push(*first, 0, 200, 0, before);
  KernelStatistics saved;
  ASSERT_TRUE(first->CopyStatistics(saved));
  EXPECT_EQ(saved.frames, 200u);
  ASSERT_EQ(saved.mean.size(), 64u);

  std::vector<FrameScore> went_on, restored, fresh;
  push(*first, 200, 300, 1, went_on);
  auto next = TemporalScorer::Create(c, 64, NoReference(c, 64), 300);
  ASSERT_TRUE(next.ok());
  ASSERT_TRUE(next->RestoreStatistics(saved).ok());
  push(*next, 200, 300, 1, restored);
  auto anew = TemporalScorer::Create(c, 64, NoReference(c, 64), 300);
  ASSERT_TRUE(anew.ok());
  push(*anew, 200, 300, 1, fresh);
  ASSERT_EQ(went_on.size(), 100u);
  ASSERT_EQ(restored.size(), 100u);
  ASSERT_EQ(fresh.size(), 100u);
  int fresh_differs = 0;
  for (std::size_t i = 0; i < 100; ++i) {
    EXPECT_EQ(restored[i].tntk, went_on[i].tntk) << i;
    EXPECT_TRUE(restored[i].settled) << i;
    EXPECT_TRUE(std::equal(restored[i].kernel_feature.begin(), restored[i].kernel_feature.end(),
                           went_on[i].kernel_feature.begin()))
        << i;
    EXPECT_EQ(fresh[i].settled, i >= 24) << i;
    if (std::abs(fresh[i].tntk - went_on[i].tntk) > 1e-6 * went_on[i].tntk) ++fresh_differs;
  }
  EXPECT_GE(fresh_differs, 24);  // at least the unsettled stretch is on another scale
}

TEST(TemporalScorer, RestoreStatisticsRefusesWhatItCannotUseAndChangesNothing) {
  auto c = Params(5, 2);
  c.features = config::FeatureScaling::kStandardised;
  auto make = [&](config::ValuationConfig cc) {
    auto s = TemporalScorer::Create(cc, 8, NoReference(cc, 8), 300);
    EXPECT_TRUE(s.ok());
    return std::move(*s);
  };
  KernelStatistics good{100, std::vector<double>(8, 0.1), std::vector<double>(8, 0.01)};
  auto expect_refused = [&](TemporalScorer& s, const KernelStatistics& k, const std::string& why) {
    Status r = s.RestoreStatistics(k);
    EXPECT_EQ(r.code(), Code::kInvalidArgument) << why;
    EXPECT_NE(r.message().find(why), std::string::npos) << r.message();
    KernelStatistics now;
    EXPECT_TRUE(s.CopyStatistics(now));
    EXPECT_EQ(now.frames, 0u) << why;  // unchanged: still a new scorer's
  };
  auto s = make(c);
  auto wide = good;
  wide.var.push_back(0.01);
  expect_refused(s, wide, "width 8/9");
  auto nan = good;
  nan.mean[3] = std::nan("");
  expect_refused(s, nan, "mean 3 is not finite");
  auto negative = good;
  negative.var[5] = -1;
  expect_refused(s, negative, "variance 5 is");
  auto none = good;
  none.frames = 0;
  expect_refused(s, none, "no frames");
  // After a frame has been valued, and with raw features, nothing to restore.
  auto busy = make(c);
  std::vector<FrameScore> out;
  std::vector<double> f(8, 1.0);
  f[0] = 2;
  ASSERT_TRUE(busy.Push(0, 0, std::chrono::milliseconds(0), f, out).ok());
  EXPECT_NE(busy.RestoreStatistics(good).message().find("has valued 1 frames"), std::string::npos);
  auto raw_config = c;
  raw_config.features = config::FeatureScaling::kRaw;
  auto raw = make(raw_config);
  EXPECT_NE(raw.RestoreStatistics(good).message().find("raw"), std::string::npos);
  KernelStatistics unused;
  EXPECT_FALSE(raw.CopyStatistics(unused));
  EXPECT_TRUE(s.RestoreStatistics(good).ok());
  KernelStatistics now;
  ASSERT_TRUE(s.CopyStatistics(now));
  EXPECT_EQ(now.frames, 100u);
  EXPECT_EQ(now.var, good.var);
}

// kappa = "auto", kappa_update = "block": one kappa per block, from the
// block before; the first block ranks by TNTK alone.
TEST(TemporalScorer, KappaIsOnePerBlockFromTheBlockBefore) {
  auto c = Params(5, 2);
  c.kappa.reset();
  c.kappa_update = config::KappaUpdate::kBlock;
  c.mmd.reservoir = 16;
  c.mmd.refresh_frames = 8;
  c.mmd.reference = config::MmdReferenceSource::kRolling;
  const std::int64_t block = 50;
  auto x = Walk(200, 6, 11);
  auto scorer = TemporalScorer::Create(c, 6, MmdReference::Rolling(c.mmd, 6), block);
  ASSERT_TRUE(scorer.ok());
  std::vector<FrameScore> out;
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::span<const double> f(x[i].data(), 6);
    ASSERT_TRUE(scorer->Push(i, 0, std::chrono::milliseconds(100 * i), f, out).ok());
  }
  scorer->EndSegment(out);
  ASSERT_EQ(out.size(), x.size());
  for (std::size_t b = 0; b < 4; ++b) {
    double t = 0, d = 0;
    std::size_t nd = 0;
    for (std::size_t i = b * block; i < (b + 1) * block; ++i) {
      EXPECT_EQ(out[i].kappa, out[b * block].kappa) << "block " << b << ", frame " << i;
      EXPECT_EQ(out[i].mmd_in_value, b > 0 && out[i].mmd_ready) << i;
      const double want = -(out[i].kappa * out[i].tntk + (out[i].mmd_in_value ? out[i].mmd : 0));
      EXPECT_DOUBLE_EQ(out[i].value, want) << i;
      t += out[i].tntk;
      if (out[i].mmd_ready) d += out[i].mmd, ++nd;
    }
    if (b == 0) {
      EXPECT_EQ(out[0].kappa, c.eps);
    }
    if (b + 1 < 4) {
      // The next block's kappa: this block's mean FL-MMD over its mean TNTK.
      ASSERT_GT(nd, 0u);
      EXPECT_NEAR(out[(b + 1) * block].kappa, (d / nd) / (t / block), 1e-12) << b;
    }
  }
}

TEST(TemporalScorer, RestartBlockStartsTheNextBlockAtOnce) {
  auto c = Params(5, 2);
  c.kappa.reset();
  c.kappa_update = config::KappaUpdate::kBlock;
  auto x = Walk(60, 6, 12);
  auto scorer = TemporalScorer::Create(c, 6, NoReference(c, 6), 1000);
  ASSERT_TRUE(scorer.ok());
  std::vector<FrameScore> out;
  double t = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::span<const double> f(x[i].data(), 6);
    ASSERT_TRUE(scorer->Push(i, 0, std::chrono::milliseconds(100 * i), f, out).ok());
    if (i == 29) {
      scorer->EndSegment(out);
      ASSERT_EQ(out.size(), 30u);
      for (const auto& s : out) t += s.tntk;
      scorer->RestartBlock();
    }
  }
  scorer->EndSegment(out);
  ASSERT_EQ(out.size(), 60u);
  EXPECT_EQ(out[29].kappa, c.eps);
  // No FL-MMD yet: the new block scales TNTK by 1 / its mean in the last.
  EXPECT_NEAR(out[30].kappa, 30 / t, 1e-12);
  EXPECT_FALSE(out[30].mmd_in_value);
}

}  // namespace
}  // namespace framescope::valuation
