#include "framescope/evaluation/result_index.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace framescope::evaluation {

Stats Of(const std::vector<double>& xs) {
  Stats s;
  double sum = 0;
  for (double x : xs)
    if (!std::isnan(x)) {
      sum += x;
      ++s.n;
    }
  if (s.n == 0) return s;
  s.mean = sum / s.n;
  double sq = 0;
  for (double x : xs)
    if (!std::isnan(x)) sq += (x - s.mean) * (x - s.mean);
  s.sd = s.n > 1 ? std::sqrt(sq / (s.n - 1)) : 0;
  return s;
}

std::string F3(double x) {
  if (std::isnan(x)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.3f", x);
  return b;
}

std::string MeanSd(const Stats& s) {
  if (s.n == 0) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.3f ± %.4f", s.mean, s.sd);
  return b;
}

std::string Rate(double r) {
  char b[16];
  std::snprintf(b, sizeof b, "%g%%", 100 * r);
  return b;
}

bool IsFrameScope(const std::string& method) {
  return method.rfind("framescope", 0) == 0;
}

ResultIndex IndexResults(const std::vector<ResultRow>& rows) {
  ResultIndex ix;
  std::set<double> rates;
  std::set<std::int64_t> seeds;
  for (const auto& r : rows) {
    ix.arms[{r.method, r.rate, r.seed}][r.phase] = &r;
    if (std::find(ix.methods.begin(), ix.methods.end(), r.method) == ix.methods.end())
      ix.methods.push_back(r.method);
    rates.insert(r.rate);
    seeds.insert(r.seed);
    ix.phases = std::max(ix.phases, r.phase);
    ix.phase_names[r.phase] = r.phase_name;
  }
  ix.rates.assign(rates.begin(), rates.end());
  ix.seeds.assign(seeds.begin(), seeds.end());
  return ix;
}

}  // namespace framescope::evaluation
