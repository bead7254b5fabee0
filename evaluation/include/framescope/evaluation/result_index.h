// results.csv's rows indexed by arm and phase, and the few statistics and
// number formats the report's tables share (report.cpp, report_plots.cpp,
// invariants.cpp). Pure functions of the rows; the index points into them,
// so the rows must outlive it.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "framescope/evaluation/results.h"

namespace framescope::evaluation {

// Mean and sample standard deviation of the defined (non-NaN) values.
struct Stats {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double sd = std::numeric_limits<double>::quiet_NaN();
  int n = 0;
};
Stats Of(const std::vector<double>& xs);

std::string F3(double x);            // "0.123", "-" for NaN
std::string MeanSd(const Stats& s);  // "0.123 ± 0.0045", "-" for none
std::string Rate(double r);          // 0.05 -> "5%"
bool IsFrameScope(const std::string& method);

// (method, rate, seed) -> phase -> row.
using ArmKey = std::tuple<std::string, double, std::int64_t>;

struct ResultIndex {
  std::map<ArmKey, std::map<int, const ResultRow*>> arms;
  std::vector<std::string> methods;  // in first-seen order
  std::vector<double> rates;         // ascending
  std::vector<std::int64_t> seeds;   // ascending
  int phases = 0;                    // the last phase's number
  std::map<int, std::string> phase_names;
};
ResultIndex IndexResults(const std::vector<ResultRow>& rows);

// One method at one rate over the seeds, at phase p: `get` of each row.
template <class Get>
Stats Column(const ResultIndex& ix, const std::string& method, double rate, int phase, Get get) {
  std::vector<double> xs;
  for (auto seed : ix.seeds) {
    auto arm = ix.arms.find({method, rate, seed});
    if (arm == ix.arms.end()) continue;
    auto row = arm->second.find(phase);
    if (row != arm->second.end()) xs.push_back(get(*row->second));
  }
  return Of(xs);
}

// The mean AP@50 column, the one most tables and plots show.
inline Stats MeanAp50(const ResultIndex& ix, const std::string& method, double rate, int phase) {
  return Column(ix, method, rate, phase, [](const ResultRow& r) { return r.map50; });
}

}  // namespace framescope::evaluation
