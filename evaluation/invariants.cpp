#include "framescope/evaluation/invariants.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "framescope/evaluation/result_index.h"

namespace framescope::evaluation {

std::vector<std::string> CheckInvariants(const std::vector<ResultRow>& rows,
                                         std::int64_t block_frames) {
  std::vector<std::string> out;
  const ResultIndex ix = IndexResults(rows);
  // 1. The same frames: per phase one stream digest and one count.
  bool same = true;
  for (int p = 1; p <= ix.phases; ++p) {
    std::set<std::string> digests;
    for (const auto& r : rows)
      if (r.phase == p) digests.insert(r.stream_digest + "/" + std::to_string(r.frames_streamed));
    if (digests.size() > 1) {
      same = false;
      out.push_back("VIOLATED: phase " + std::to_string(p) + ": arms streamed " +
                    std::to_string(digests.size()) + " different frame sequences");
    }
  }
  if (same) out.push_back("ok: every arm streamed the same frames in every phase");
  // 2. The rate: ceil over selection blocks adds at most a frame a block.
  bool at_rate = true;
  for (const auto& r : rows) {
    if (r.phase == 0) continue;  // the first head: nothing streamed yet
    const double share =
        static_cast<double>(r.frames_selected) / std::max<std::int64_t>(1, r.frames_streamed);
    // Every policy selects exactly ceil(rate * n) of each block (random is
    // block-random): a share off by more than a frame a block is a bug.
    const double blocks = 1 + static_cast<double>(r.frames_streamed) /
                                  static_cast<double>(std::max<std::int64_t>(1, block_frames));
    const double tolerance =
        (blocks + 1) / static_cast<double>(std::max<std::int64_t>(1, r.frames_streamed));
    if (std::abs(share - r.rate) > tolerance) {
      at_rate = false;
      char b[200];
      std::snprintf(b, sizeof b, "VIOLATED: %s rate %g seed %lld phase %d selected %.3f",
                    r.method.c_str(), r.rate, static_cast<long long>(r.seed), r.phase, share);
      out.push_back(b);
    }
  }
  if (at_rate) out.push_back("ok: every arm selected each phase at its stated rate");
  // 3. The 100% arm: the same selections for every method that ran it (their
  // accuracy may differ: each replays by its own ranking).
  bool full_same = true, any_full = false;
  for (auto s : ix.seeds)
    for (int p = 1; p <= ix.phases; ++p) {
      std::set<std::string> seen;
      for (const auto& r : rows)
        if (r.rate == 1.0 && r.seed == s && r.phase == p) {
          any_full = true;
          seen.insert(r.selected_digest);
        }
      if (seen.size() > 1) {
        full_same = false;
        out.push_back("VIOLATED: the 100% arm differs between methods at seed " +
                      std::to_string(s) + ", phase " + std::to_string(p));
      }
    }
  if (any_full && full_same)
    out.push_back("ok: at 100% every method that ran it selected the same frames");
  return out;
}

}  // namespace framescope::evaluation
