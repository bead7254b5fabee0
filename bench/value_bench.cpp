// Per-frame valuation cost after the backbone: BM_FrameValue/<d>/<w> on a
// synthetic stream (a slow random walk with occasional jumps, so windows are
// neither all duplicates nor all orthogonal). FL-MMD uses the "linear"
// kernel here so the numbers isolate the temporal part, which is the O(w d)
// claim; BM_FrameMmd measures the FL-MMD kernels on their own.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "framescope/valuation/temporal_scorer.h"

namespace {

using framescope::valuation::FrameScore;
using framescope::valuation::MmdReference;
using framescope::valuation::ReferenceSet;
using framescope::valuation::TemporalScorer;

class Stream {
 public:
  explicit Stream(std::size_t d) : x_(d), rng_(42) {
    for (auto& v : x_) v = normal_(rng_);
  }
  const std::vector<double>& Next() {
    bool jump = uniform_(rng_) < 0.02;
    for (auto& v : x_) v = jump ? normal_(rng_) : v + 0.05 * normal_(rng_);
    return x_;
  }

 private:
  std::vector<double> x_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

MmdReference MakeReference(const framescope::config::MmdConfig& c, std::size_t d, std::size_t n) {
  Stream s(d);
  std::vector<double> rows;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = s.Next();
    rows.insert(rows.end(), x.begin(), x.end());
  }
  auto set = ReferenceSet::FromRows(rows, d);
  return std::move(MmdReference::FromProfile(c, *set)).value();
}

void BM_FrameValue(benchmark::State& state) {
  const auto d = static_cast<std::size_t>(state.range(0));
  framescope::config::ValuationConfig c;
  c.window = state.range(1);
  c.mmd.kernel = "linear";
  auto scorer = TemporalScorer::Create(c, d, MakeReference(c.mmd, d, 64));
  Stream stream(d);
  std::vector<FrameScore> out;
  out.reserve(scorer->max_final_per_call());
  std::uint64_t seq = 0;
  for (auto _ : state) {
    out.clear();
    auto st = scorer->Push(seq, 0, std::chrono::nanoseconds(seq), stream.Next(), out);
    benchmark::DoNotOptimize(out.data());
    if (!st.ok()) state.SkipWithError(st.message().c_str());
    ++seq;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_FrameMmd(benchmark::State& state) {
  const char* kernels[] = {"rbf", "rff", "linear"};
  const auto d = static_cast<std::size_t>(state.range(1));
  framescope::config::MmdConfig c;
  c.kernel = kernels[state.range(0)];
  state.SetLabel(c.kernel);
  MmdReference ref = MakeReference(c, d, 256);
  Stream stream(d);
  std::vector<double> u(d);
  for (auto _ : state) {
    const auto& x = stream.Next();
    double n = 0;
    for (double v : x) n += v * v;
    n = std::sqrt(n);
    for (std::size_t k = 0; k < d; ++k) u[k] = x[k] / n;
    benchmark::DoNotOptimize(ref.Distance(u));
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_FrameValue)->ArgsProduct({{128, 720, 2048}, {3, 5, 9}})->ArgNames({"d", "w"});
BENCHMARK(BM_FrameMmd)->ArgsProduct({{0, 1, 2}, {720}})->ArgNames({"kernel", "d"});
