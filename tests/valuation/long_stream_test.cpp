// Fixed memory: over a 100,000-frame synthetic stream the scorer and the
// selector allocate nothing after warm-up, and RSS does not grow. (Speed
// over the stream is measured by framescope-bench, not here.)
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <random>

#include "alloc_counter.h"
#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"

namespace framescope::valuation {
namespace {

long RssKiB() {
  long pages_total = 0, pages_rss = 0;
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return -1;
  if (std::fscanf(f, "%ld %ld", &pages_total, &pages_rss) != 2) pages_rss = -1;
  std::fclose(f);
  return pages_rss * (::sysconf(_SC_PAGESIZE) / 1024);
}

TEST(LongStream, NoAllocationsAndFlatRssOver100kFrames) {
  constexpr std::size_t kDim = 128;
  constexpr std::uint64_t kFrames = 100'000, kWarmUp = 2'000;
  // The defaults: w = 5, standardised features, kappa per block, an exact
  // RBF FL-MMD over a rolling reference, refitted in place every 64 frames
  // (its first build, during warm-up, is the one allocation).
  config::ValuationConfig vc;
  vc.mmd.reservoir = 64;
  auto scorer = TemporalScorer::Create(vc, kDim, MmdReference::Rolling(vc.mmd, kDim), 300);
  ASSERT_TRUE(scorer.ok());
  config::SelectionConfig sc;  // block-topk, 10%, 300-frame blocks, logdet
  ASSERT_EQ(sc.diversity, config::Diversity::kLogdet) << "the test is of the default";
  auto selector = MakeSelector(sc, kDim);
  ASSERT_TRUE(selector.ok());

  std::vector<FrameScore> scores;
  scores.reserve(scorer->max_final_per_call());
  std::vector<Decision> decisions;
  decisions.reserve((*selector)->max_decisions_per_call() * scores.capacity());
  std::vector<double> x(kDim);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g;
  for (auto& v : x) v = g(rng);

  std::uint64_t selected = 0, allocs_at_warm = 0;
  long rss_at_warm = 0;
  for (std::uint64_t seq = 0; seq < kFrames; ++seq) {
    if (seq == kWarmUp) {
      allocs_at_warm = framescope::bench::AllocationsSoFar();
      rss_at_warm = RssKiB();
    }
    const bool jump = seq % 97 == 0;
    for (auto& v : x) v = jump ? g(rng) : v + 0.05 * g(rng);
    scores.clear();
    ASSERT_TRUE(scorer->Push(seq, 0, std::chrono::milliseconds(33 * seq), x, scores).ok());
    for (const FrameScore& s : scores) {
      decisions.clear();
      Candidate c{s.seq, s.value, s.stream_time, 0, !s.degenerate};
      c.feature = s.kernel_feature;  // the default diversity needs them
      (*selector)->Offer(c, decisions);
      for (const Decision& d : decisions) selected += d.selected;
    }
  }
  const std::uint64_t allocs = framescope::bench::AllocationsSoFar() - allocs_at_warm;
  const long rss_growth = RssKiB() - rss_at_warm;
  EXPECT_TRUE(scorer->reference().ready());
  EXPECT_EQ(allocs, 0u) << "allocations after warm-up";
  EXPECT_LT(rss_growth, 1024) << "RSS grew by " << rss_growth << " KiB";
  EXPECT_NEAR(static_cast<double>(selected), 0.1 * kFrames, 300);
}

}  // namespace
}  // namespace framescope::valuation
