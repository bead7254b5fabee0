// Per-frame valuation cost after the backbone: BM_FrameValue/<d>/<w> on a
// synthetic stream (a slow random walk with occasional jumps, so windows are
// neither all duplicates nor all orthogonal). FL-MMD uses the "linear"
// kernel here so the numbers isolate the temporal part, which is the O(w d)
// claim; BM_FrameMmd measures the FL-MMD kernels on their own.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <random>
#include <span>
#include <vector>

#include "framescope/valuation/temporal_scorer.h"

namespace {

using framescope::valuation::FrameScore;
using framescope::valuation::MmdReference;
using framescope::valuation::ReferenceSet;
using framescope::valuation::TemporalScorer;

// Frames are generated before timing starts (drawing d normals per frame
// would cost more than valuing it) and replayed in a cycle.
class Stream {
 public:
  explicit Stream(std::size_t d, std::size_t frames = 4096) : d_(d), data_(d * frames) {
    std::mt19937_64 rng(42);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    std::vector<double> x(d);
    for (auto& v : x) v = normal(rng);
    for (std::size_t f = 0; f < frames; ++f) {
      bool jump = uniform(rng) < 0.02;
      for (std::size_t k = 0; k < d; ++k) {
        x[k] = jump ? normal(rng) : x[k] + 0.05 * normal(rng);
        data_[f * d + k] = x[k];
      }
    }
  }
  std::span<const double> Next() {
    std::span<const double> row(data_.data() + next_ * d_, d_);
    next_ = (next_ + 1) % (data_.size() / d_);
    return row;
  }

 private:
  std::size_t d_;
  std::vector<double> data_;
  std::size_t next_ = 0;
};

MmdReference MakeReference(const framescope::config::MmdConfig& c, std::size_t d, std::size_t n) {
  Stream s(d, n);
  std::vector<double> rows;
  for (std::size_t i = 0; i < n; ++i) {
    auto x = s.Next();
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

// Flat in stream length: the cost per frame of streams of 1k, 10k and 100k
// frames (d = 528, the default backbone, w = 5, each run a fresh scorer). Equal ns_per_frame
// across the three means nothing grows with the stream.
void BM_FrameValueStream(benchmark::State& state) {
  const std::size_t d = 528;
  const auto frames = static_cast<std::uint64_t>(state.range(0));
  framescope::config::ValuationConfig c;
  c.mmd.kernel = "linear";
  Stream stream(d);
  std::vector<FrameScore> out;
  for (auto _ : state) {
    auto scorer = TemporalScorer::Create(c, d, MakeReference(c.mmd, d, 64));
    out.reserve(scorer->max_final_per_call());
    auto start = std::chrono::steady_clock::now();
    for (std::uint64_t seq = 0; seq < frames; ++seq) {
      out.clear();
      auto st = scorer->Push(seq, 0, std::chrono::nanoseconds(seq), stream.Next(), out);
      benchmark::DoNotOptimize(out.data());
      if (!st.ok()) state.SkipWithError(st.message().c_str());
    }
    auto ns =
        std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - start).count();
    state.SetIterationTime(ns / 1e9);
    state.counters["ns_per_frame"] = ns / static_cast<double>(frames);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(frames));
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
    auto x = stream.Next();
    double n = 0;
    for (double v : x) n += v * v;
    n = std::sqrt(n);
    for (std::size_t k = 0; k < d; ++k) u[k] = x[k] / n;
    benchmark::DoNotOptimize(ref.Distance(u));
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_FrameValue)->ArgsProduct({{128, 528, 2048}, {3, 5, 9}})->ArgNames({"d", "w"});
BENCHMARK(BM_FrameValueStream)
    ->Arg(1000)
    ->Arg(10000)
    ->Arg(100000)
    ->ArgName("frames")
    ->UseManualTime()
    ->Iterations(3);
BENCHMARK(BM_FrameMmd)->ArgsProduct({{0, 1, 2}, {528}})->ArgNames({"kernel", "d"});
