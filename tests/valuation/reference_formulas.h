// The formulas of docs/valuation.md written the slow, obvious way (whole segment
// at once, explicit matrix inverse), to check the streaming scorer against.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "framescope/config/config.h"

namespace framescope::valuation::testing {

struct RefScore {
  double tntk, dynamics, w_s;
};

inline double RefTrace(const std::vector<Eigen::VectorXd>& u, int first, int n, double eps,
                       double beta) {
  Eigen::MatrixXd k(n, n);
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b) k(a, b) = u[first + a].dot(u[first + b]) + beta;
  Eigen::MatrixXd inv = (k + eps * Eigen::MatrixXd::Identity(n, n)).fullPivLu().inverse();
  return inv.trace();
}

// One segment: x[i] are raw features.
inline std::vector<RefScore> RefSegment(const std::vector<Eigen::VectorXd>& x,
                                        const config::ValuationConfig& c) {
  const int n = static_cast<int>(x.size());
  const int w = static_cast<int>(c.window);
  const int s = static_cast<int>(c.stride > 0 ? c.stride : c.window / 2);
  std::vector<Eigen::VectorXd> u;
  for (const auto& v : x) u.push_back(v / v.norm());
  std::vector<double> m(n, 0.0);
  for (int i = 0; i + 1 < n; ++i) m[i] = 1 - u[i].dot(u[i + 1]);
  if (n >= 2) m[n - 1] = m[n - 2];
  std::vector<double> num(n, 0), den(n, 0);
  auto apply = [&](int first, int len, int centre, bool only_uncovered) {
    // eps scales with the kernel's mean diagonal, 1 + beta for unit features.
    double t = RefTrace(u, first, len, c.eps * (1 + c.beta), c.beta);
    for (int i = first; i < first + len; ++i) {
      if (only_uncovered && den[i] > 0) continue;
      double wp = std::pow(c.lambda, std::abs(i - centre));
      num[i] += t * wp;
      den[i] += wp;
    }
  };
  int windows = 0;
  for (int j = 0; s * j + w - 1 <= n - 1; ++j, ++windows) apply(s * j, w, s * j + w / 2, false);
  if (windows == 0) {
    apply(0, n, (n - 1) / 2, false);
  } else if (std::any_of(den.begin(), den.end(), [](double d) { return d == 0; })) {
    apply(n - w, w, n - w + w / 2, true);
  }
  std::vector<RefScore> out;
  for (int i = 0; i < n; ++i) {
    double ws = m[i] > c.theta ? 1 + m[i] / c.theta : 1;
    double tntk = c.dynamics == config::Dynamics::kPaper ? (num[i] * ws) / (den[i] * ws)
                                                         : (num[i] / den[i]) / ws;
    out.push_back({tntk, m[i], ws});
  }
  return out;
}

// FL-MMD with the RBF kernel, sigma = median pairwise distance of R.
inline double RefMmd(const Eigen::VectorXd& x, const std::vector<Eigen::VectorXd>& r_raw) {
  std::vector<Eigen::VectorXd> r;
  for (const auto& v : r_raw) r.push_back(v / v.norm());
  std::vector<double> d;
  for (size_t i = 0; i < r.size(); ++i)
    for (size_t j = i + 1; j < r.size(); ++j) d.push_back((r[i] - r[j]).norm());
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  double sigma = d[d.size() / 2];
  auto k = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return std::exp(-(a - b).squaredNorm() / (2 * sigma * sigma));
  };
  Eigen::VectorXd u = x / x.norm();
  double nn = static_cast<double>(r.size()), cross = 0, ref = 0;
  for (const auto& rk : r) cross += k(u, rk);
  for (const auto& rk : r)
    for (const auto& rl : r) ref += k(rk, rl);
  return std::sqrt(std::max(0.0, k(u, u) - 2 / nn * cross + ref / (nn * nn)));
}

}  // namespace framescope::valuation::testing
