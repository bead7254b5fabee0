#include "framescope/valuation/ntk.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

namespace framescope::valuation {
namespace {

double Trace(const Eigen::MatrixXd& k, double eps) {
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = k;
  std::vector<double> scratch(2 * static_cast<std::size_t>(k.rows() * k.rows()));
  return TraceOfInverse(rm.data(), static_cast<std::size_t>(k.rows()),
                        static_cast<std::size_t>(k.rows()), eps, scratch.data());
}

TEST(TraceOfInverse, IdenticalFramesGiveTheRedundancyBound) {
  // K = all ones: eigenvalues w (once) and 0 (w - 1 times).
  for (int w : {3, 5, 9}) {
    double eps = 1e-3;
    double expected = (w - 1) / eps + 1 / (w + eps);
    EXPECT_NEAR(Trace(Eigen::MatrixXd::Ones(w, w), eps), expected, 1e-9 * expected) << w;
  }
}

TEST(TraceOfInverse, OrthogonalFramesGiveWOverOnePlusEps) {
  EXPECT_NEAR(Trace(Eigen::MatrixXd::Identity(5, 5), 1e-3), 5 / 1.001, 1e-12);
}

TEST(TraceOfInverse, MatchesAnExplicitInverseOnRandomGrams) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 50; ++trial) {
    int n = 3 + trial % 7;
    Eigen::MatrixXd x(n, 4);
    for (int i = 0; i < x.size(); ++i) x.data()[i] = g(rng);
    Eigen::MatrixXd k = x * x.transpose();  // rank <= 4: singular for n > 4
    double eps = 1e-2;
    double expected = (k + eps * Eigen::MatrixXd::Identity(n, n)).inverse().trace();
    EXPECT_NEAR(Trace(k, eps), expected, 1e-9 * expected);
  }
}

TEST(TraceOfInverse, ReportsANonPositiveDefiniteMatrix) {
  Eigen::MatrixXd k = -Eigen::MatrixXd::Identity(3, 3);
  EXPECT_LT(Trace(k, 1e-3), 0);
}

}  // namespace
}  // namespace framescope::valuation
