#include "framescope/valuation/mmd.h"

#include <gtest/gtest.h>

#include <random>

#include "reference_formulas.h"

namespace framescope::valuation {
namespace {

struct Data {
  std::vector<Eigen::VectorXd> rows;
  std::vector<double> flat;
};

Data Cloud(int n, int d, double spread, std::uint64_t seed, double shift = 0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Data out;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd v(d);
    for (int k = 0; k < d; ++k) v(k) = (k == 0 ? 3.0 : 0.0) + shift * (k == 1) + spread * g(rng);
    out.rows.push_back(v);
    out.flat.insert(out.flat.end(), v.data(), v.data() + d);
  }
  return out;
}

std::vector<double> Unit(const Eigen::VectorXd& v) {
  Eigen::VectorXd u = v / v.norm();
  return {u.data(), u.data() + u.size()};
}

TEST(Mmd, ExactRbfMatchesTheFormula) {
  auto ref = Cloud(60, 8, 1.0, 1);
  auto set = ReferenceSet::FromRows(ref.flat, 8);
  ASSERT_TRUE(set.ok());
  config::MmdConfig c;
  auto mmd = MakeMmd(c, *set);
  ASSERT_TRUE(mmd.ok());
  auto probe = Cloud(20, 8, 1.5, 2, 2.0);
  for (const auto& x : probe.rows) {
    double want = testing::RefMmd(x, ref.rows);
    EXPECT_NEAR((*mmd)->Distance(Unit(x)), want, 1e-9 * std::max(1.0, want));
  }
}

TEST(Mmd, FarFramesAreFartherThanNearOnes) {
  auto ref = Cloud(50, 8, 0.3, 3);
  config::MmdConfig c;
  auto mmd = MakeMmd(c, *ReferenceSet::FromRows(ref.flat, 8));
  auto near = Cloud(1, 8, 0.3, 4).rows[0];
  auto far = Cloud(1, 8, 0.3, 5, 6.0).rows[0];
  EXPECT_LT((*mmd)->Distance(Unit(near)), (*mmd)->Distance(Unit(far)));
}

// Stated tolerance: D = 4096 random Fourier features estimate the exact
// RBF FL-MMD within 0.03 (the estimator's error shrinks as 1/sqrt(D)).
TEST(Mmd, RandomFourierFeaturesApproximateTheExactKernel) {
  auto ref = Cloud(80, 16, 1.0, 6);
  auto set = *ReferenceSet::FromRows(ref.flat, 16);
  config::MmdConfig exact_c, rff_c;
  rff_c.kernel = config::MmdKernel::kRff;
  rff_c.rff_features = 4096;
  auto exact = MakeMmd(exact_c, set);
  auto rff = MakeMmd(rff_c, set);
  ASSERT_TRUE(rff.ok());
  EXPECT_DOUBLE_EQ((*rff)->sigma(), (*exact)->sigma());
  auto probe = Cloud(30, 16, 1.5, 7, 1.0);
  double worst = 0;
  for (const auto& x : probe.rows) {
    auto u = Unit(x);
    worst = std::max(worst, std::abs((*rff)->Distance(u) - (*exact)->Distance(u)));
  }
  EXPECT_LT(worst, 0.03);
}

// bandwidth_scale multiplies the median heuristic's sigma, for both RBF
// kernels. In 16 dimensions a narrower kernel sees no reference near any
// frame and gives every frame of a cloud about the same distance (it
// saturates: the coefficient of variation of the distances falls); a wider
// one tends to the distance from the reference's mean and spreads them.
TEST(Mmd, BandwidthScaleMultipliesTheMedianHeuristic) {
  auto ref = Cloud(80, 16, 1.0, 6);
  auto set = *ReferenceSet::FromRows(ref.flat, 16);
  auto probe = Cloud(40, 16, 1.0, 7);
  for (auto kernel : {config::MmdKernel::kRbf, config::MmdKernel::kRff}) {
    SCOPED_TRACE(config::Name(kernel));
    auto cv = [&](double scale, double* sigma) {
      config::MmdConfig c;
      c.kernel = kernel;
      c.rff_features = 4096;
      c.bandwidth_scale = scale;
      auto mmd = MakeMmd(c, set);
      EXPECT_TRUE(mmd.ok());
      *sigma = (*mmd)->sigma();
      std::vector<double> d;
      for (const auto& x : probe.rows) d.push_back((*mmd)->Distance(Unit(x)));
      double mean = 0, sq = 0;
      for (double x : d) mean += x / static_cast<double>(d.size());
      for (double x : d) sq += (x - mean) * (x - mean) / static_cast<double>(d.size());
      return std::sqrt(sq) / mean;
    };
    double median = 0, narrow = 0, wide = 0;
    const double cv_median = cv(1.0, &median), cv_narrow = cv(0.25, &narrow),
                 cv_wide = cv(4.0, &wide);
    EXPECT_DOUBLE_EQ(narrow, 0.25 * median);
    EXPECT_DOUBLE_EQ(wide, 4.0 * median);
    EXPECT_LT(cv_narrow, 0.5 * cv_median) << cv_narrow << " against " << cv_median;
    EXPECT_GT(cv_wide, 1.1 * cv_median) << cv_wide << " against " << cv_median;
  }
}

TEST(Mmd, LinearIsDistanceToTheMeanUnitFeature) {
  auto ref = Cloud(10, 4, 1.0, 8);
  config::MmdConfig c;
  c.kernel = config::MmdKernel::kLinear;
  auto mmd = MakeMmd(c, *ReferenceSet::FromRows(ref.flat, 4));
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(4);
  for (const auto& r : ref.rows) mean += r / r.norm();
  mean /= 10;
  Eigen::VectorXd x(4);
  x << 1, -2, 0.5, 3;
  auto u = Unit(x);
  EXPECT_NEAR((*mmd)->Distance(u), (Eigen::Map<Eigen::VectorXd>(u.data(), 4) - mean).norm(), 1e-12);
}

TEST(MmdReference, ReservoirFreezesOnceFull) {
  config::MmdConfig c;
  c.reservoir = 5;
  auto r = MmdReference::Reservoir(c, 3);
  auto data = Cloud(8, 3, 1.0, 9);
  for (int i = 0; i < 5; ++i) {
    EXPECT_FALSE(r.ready()) << i;
    ASSERT_TRUE(r.Offer(Unit(data.rows[i])).ok());
  }
  EXPECT_TRUE(r.ready());
  EXPECT_EQ(r.reservoir_rows().size(), 15u);
  ASSERT_TRUE(r.Offer(Unit(data.rows[6])).ok());
  EXPECT_EQ(r.reservoir_rows().size(), 15u) << "frozen: later frames are not added";
}

// A rolling reference is the last n frames: built once the ring is full,
// rebuilt every refresh_frames, and equal to an exact RBF MMD on the last n.
TEST(MmdReference, RollingIsTheLastFramesRebuiltEveryRefresh) {
  config::MmdConfig c;
  c.reservoir = 8;
  c.refresh_frames = 4;
  auto r = MmdReference::Rolling(c, 3);
  auto data = Cloud(30, 3, 1.0, 10);
  for (int i = 0; i < 30; ++i) {
    EXPECT_EQ(r.ready(), i >= 8) << i;
    ASSERT_TRUE(r.Offer(Unit(data.rows[i])).ok());
    // Built at 8 offers, then at 12, 16, ...
    EXPECT_EQ(r.builds(), i + 1 < 8 ? 0u : 1u + static_cast<unsigned>((i + 1 - 8) / 4)) << i;
  }
  EXPECT_TRUE(r.reservoir_rows().empty()) << "a rolling ring is not saved";
  // The last build was at offer 28: rows 20..27.
  std::vector<Eigen::VectorXd> last(data.rows.begin() + 20, data.rows.begin() + 28);
  auto probe = Cloud(3, 3, 1.0, 11);
  for (const auto& p : probe.rows) EXPECT_NEAR(r.Distance(Unit(p)), testing::RefMmd(p, last), 1e-9);
  // Refitted in place, each kernel equals one made from those rows.
  std::vector<double> flat;
  for (const auto& v : last) {
    const auto u = Unit(v);
    flat.insert(flat.end(), u.begin(), u.end());
  }
  for (config::MmdKernel kernel :
       {config::MmdKernel::kRbf, config::MmdKernel::kRff, config::MmdKernel::kLinear}) {
    config::MmdConfig k = c;
    k.kernel = kernel;
    auto refitted = MmdReference::Rolling(k, 3);
    for (int i = 0; i < 30; ++i) ASSERT_TRUE(refitted.Offer(Unit(data.rows[i])).ok());
    auto fresh = MmdReference::FromProfile(k, *ReferenceSet::FromRows(flat, 3));
    ASSERT_TRUE(fresh.ok());
    for (const auto& p : probe.rows)
      EXPECT_NEAR(refitted.Distance(Unit(p)), fresh->Distance(Unit(p)), 1e-9)
          << config::Name(kernel);
  }
}

// The audit's finding: a frozen reference of the first frames saturates
// after a shift (every later frame equally far); a rolling one follows it,
// so the distance varies again within the new condition.
TEST(MmdReference, RollingDoesNotSaturateAfterAShift) {
  config::MmdConfig c;
  c.reservoir = 32;
  c.refresh_frames = 8;
  auto before = Cloud(32, 4, 0.05, 12);
  auto after = Cloud(200, 4, 0.05, 13, /*shift=*/4.0);
  auto first = MmdReference::Reservoir(c, 4);
  auto rolling = MmdReference::Rolling(c, 4);
  for (const auto& v : before.rows) {
    ASSERT_TRUE(first.Offer(Unit(v)).ok());
    ASSERT_TRUE(rolling.Offer(Unit(v)).ok());
  }
  auto cv = [](const std::vector<double>& d) {
    double mean = 0, sq = 0;
    for (double x : d) mean += x;
    mean /= static_cast<double>(d.size());
    for (double x : d) sq += (x - mean) * (x - mean);
    return std::sqrt(sq / static_cast<double>(d.size() - 1)) / mean;
  };
  std::vector<double> d_first, d_rolling;
  for (std::size_t i = 0; i < after.rows.size(); ++i) {
    const auto u = Unit(after.rows[i]);
    if (i >= 64) {  // the rolling ring holds only the new condition by now
      d_first.push_back(first.Distance(u));
      d_rolling.push_back(rolling.Distance(u));
    }
    ASSERT_TRUE(rolling.Offer(u).ok());
  }
  EXPECT_LT(cv(d_first), 0.01) << "the frozen reference saturates";
  EXPECT_GT(cv(d_rolling), 0.05);
}

TEST(ReferenceSet, RejectsDegenerateRowsAndRaggedInput) {
  std::vector<double> rows = {1, 0, 0, 0, 0, 0, 0, 1, 0};
  auto bad = ReferenceSet::FromRows(rows, 3);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(),
            "reference set: row 2 is zero or not finite (a degenerate feature)");
  EXPECT_FALSE(ReferenceSet::FromRows({1, 2, 3, 4}, 3).ok());
}

}  // namespace
}  // namespace framescope::valuation
