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

#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"

namespace {

using framescope::Status;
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

// The timed loop: one Push a benchmark iteration, from frame `seq` on.
void TimePushes(benchmark::State& state, TemporalScorer& scorer, Stream& stream,
                std::uint64_t seq) {
  std::vector<FrameScore> out;
  out.reserve(scorer.max_final_per_call());
  for (auto _ : state) {
    out.clear();
    auto st = scorer.Push(seq, 0, std::chrono::nanoseconds(seq), stream.Next(), out);
    benchmark::DoNotOptimize(out.data());
    if (!st.ok()) state.SkipWithError(st.message().c_str());
    ++seq;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_FrameValue(benchmark::State& state) {
  const auto d = static_cast<std::size_t>(state.range(0));
  framescope::config::ValuationConfig c;
  c.window = state.range(1);
  c.mmd.kernel = framescope::config::MmdKernel::kLinear;
  auto scorer = TemporalScorer::Create(c, d, MakeReference(c.mmd, d, 64), 300);
  Stream stream(d);
  std::uint64_t seq = 0;
  TimePushes(state, *scorer, stream, seq);
}

// Flat in stream length: the cost per frame of streams of 1k, 10k and 100k
// frames (d = 528, the default backbone, w = 5, each run a fresh scorer). Equal ns_per_frame
// across the three means nothing grows with the stream.
void BM_FrameValueStream(benchmark::State& state) {
  const std::size_t d = 528;
  const auto frames = static_cast<std::uint64_t>(state.range(0));
  framescope::config::ValuationConfig c;
  c.mmd.kernel = framescope::config::MmdKernel::kLinear;
  Stream stream(d);
  std::vector<FrameScore> out;
  for (auto _ : state) {
    auto scorer = TemporalScorer::Create(c, d, MakeReference(c.mmd, d, 64), 300);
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

// The whole valuation per frame as the daemon runs it at d = 528 (the
// default backbone): /0 release 1's (raw features, the first 256 frames as
// a frozen exact-RBF reference), /1 today's default (standardised features,
// a rolling exact-RBF reference of 256 rebuilt every 64 frames: the
// rebuild's O(n^2 d) is amortised over those frames). Side by side, so the
// ratio is what the new valuation costs.
void BM_FrameValueDefault(benchmark::State& state) {
  const std::size_t d = 528;
  framescope::config::ValuationConfig c;
  const bool release1 = state.range(0) == 0;
  if (release1) {
    c.features = framescope::config::FeatureScaling::kRaw;
    c.kappa_update = framescope::config::KappaUpdate::kFrame;
    c.mmd.reference = framescope::config::MmdReferenceSource::kFirst;
  }
  state.SetLabel(release1 ? "release 1" : "default");
  auto scorer = TemporalScorer::Create(
      c, d, release1 ? MmdReference::Reservoir(c.mmd, d) : MmdReference::Rolling(c.mmd, d), 300);
  Stream stream(d);
  std::vector<FrameScore> out;
  out.reserve(scorer->max_final_per_call());
  std::uint64_t seq = 0;
  for (; seq < 512; ++seq) {  // past the reservoir's fill: the steady state
    out.clear();
    if (!scorer->Push(seq, 0, std::chrono::nanoseconds(seq), stream.Next(), out).ok()) break;
  }
  TimePushes(state, *scorer, stream, seq);
}

// Valuation and selection per frame as the daemon runs them (today's
// default valuation, block-topk at 10% in blocks of 300): /0 with
// selection.diversity = "gap", /1 with "logdet" (the default: its greedy
// pass at each block's end, amortised over the block's frames), /2 with
// "strata"; sampling:1 with selection.sampling = "softrank" (its pool the
// whole block); head:1 with logdet_objects_weight and logdet_changes_weight
// at 1 (the whole block too), on object counts drawn from the frame's seq
// (the head's own cost is the learning benchmarks'). Side by side, so the
// ratios are what each choice costs.
void BM_FrameValueAndSelect(benchmark::State& state) {
  const std::size_t d = 528;
  framescope::config::ValuationConfig c;
  framescope::config::SelectionConfig sc;
  sc.diversity = static_cast<framescope::config::Diversity>(state.range(0));
  sc.sampling = static_cast<framescope::config::Sampling>(state.range(1));
  const bool head = state.range(2) != 0;
  if (head) sc.logdet_objects_weight = sc.logdet_changes_weight = 1.0;
  state.SetLabel(std::string(framescope::config::Name(sc.diversity)) + ", " +
                 std::string(framescope::config::Name(sc.sampling)) + (head ? ", head" : ""));
  auto scorer = TemporalScorer::Create(c, d, MmdReference::Rolling(c.mmd, d), sc.block_frames);
  auto selector = framescope::valuation::MakeSelector(sc, d);
  if (!scorer.ok() || !selector.ok()) {
    state.SkipWithError("cannot create the scorer or the selector");
    return;
  }
  Stream stream(d);
  std::vector<FrameScore> out;
  out.reserve(scorer->max_final_per_call());
  std::vector<framescope::valuation::Decision> decisions;
  decisions.reserve((*selector)->max_decisions_per_call());
  std::uint64_t seq = 0;
  auto push = [&] {
    out.clear();
    auto st = scorer->Push(seq, 0, std::chrono::nanoseconds(seq), stream.Next(), out);
    for (const FrameScore& f : out) {
      framescope::valuation::Candidate cand{f.seq, f.value, f.stream_time, 0, !f.degenerate};
      cand.settled = f.settled;
      cand.feature = f.kernel_feature;
      if (head) {  // 0-8 objects, a few appearing or leaving
        cand.objects = static_cast<int>((f.seq * 2654435761u >> 7) % 9);
        cand.object_changes = static_cast<int>((f.seq * 40503u >> 5) % 3);
      }
      decisions.clear();
      (*selector)->Offer(cand, decisions);
      benchmark::DoNotOptimize(decisions.data());
    }
    ++seq;
    return st;
  };
  while (seq < 600)  // past the reservoir's fill and a block: the steady state
    if (!push().ok()) break;
  for (auto _ : state)
    if (Status st = push(); !st.ok()) state.SkipWithError(st.message().c_str());
  state.SetItemsProcessed(state.iterations());
}

void BM_FrameMmd(benchmark::State& state) {
  const auto d = static_cast<std::size_t>(state.range(1));
  framescope::config::MmdConfig c;
  c.kernel = static_cast<framescope::config::MmdKernel>(state.range(0));  // rbf, rff, linear
  state.SetLabel(std::string(framescope::config::Name(c.kernel)));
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
BENCHMARK(BM_FrameValueDefault)->Arg(0)->Arg(1)->ArgName("variant");
BENCHMARK(BM_FrameValueStream)
    ->Arg(1000)
    ->Arg(10000)
    ->Arg(100000)
    ->ArgName("frames")
    ->UseManualTime()
    ->Iterations(3);
BENCHMARK(BM_FrameValueAndSelect)
    ->Args({0, 0, 0})
    ->Args({1, 0, 0})
    ->Args({2, 0, 0})
    ->Args({0, 1, 0})
    ->Args({1, 1, 0})
    ->Args({1, 0, 1})
    ->ArgNames({"diversity", "sampling", "head"});
BENCHMARK(BM_FrameMmd)->ArgsProduct({{0, 1, 2}, {528}})->ArgNames({"kernel", "d"});
