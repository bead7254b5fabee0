// The streaming FrameScope score of VALUATION.md: scene dynamics, windows
// with stride, the windowed NTK trace, per-frame aggregation in either
// dynamics mode, FL-MMD, and the value with kappa auto or fixed.
//
// Frames are pushed in order, one backbone feature each; scores come out in
// the same order, each as soon as it is final (at most w - 1 frames later,
// see "When a frame's value is final"). Per frame: O(w d) for the new Gram
// row plus one w x w Cholesky per closed window plus the FL-MMD term.
//
// Memory is fixed at Create: w unit features, a w x w Gram ring, a bounded
// queue of pending frames, the reference set. Nothing grows with the stream;
// Push and EndSegment allocate nothing (after the reservoir's one-time
// kernel build when no profile is given).
//
// Segments: a frame with a new segment id ends the previous segment first.
// At a segment's end, frames whose windows cannot close are scored with the
// windows that did; a frame that no closed window covers is scored with one
// trailing window of the segment's last min(w, length) frames (so a segment
// shorter than w forms one partial window, as VALUATION.md says).
//
// Thread-safety: one thread per scorer.
#pragma once

#include <chrono>
#include <cstdint>
#include <span>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/valuation/mmd.h"
#include "framescope/valuation/score.h"

namespace framescope::valuation {

struct ScorerCounters {
  std::uint64_t pushed = 0;
  std::uint64_t degenerate = 0;
  std::uint64_t windows_closed = 0;
  std::uint64_t segments = 0;
  std::uint64_t forced_segment_ends = 0;  // pending queue full of degenerate frames
  std::uint64_t cholesky_failures = 0;
};

class TemporalScorer {
 public:
  // `dim` is the feature width d; `reference` the FL-MMD reference (moved in).
  static Result<TemporalScorer> Create(const config::ValuationConfig& config, std::size_t dim,
                                       MmdReference reference);

  // REQUIRES: feature.size() == dim(); seq increases. Appends the scores this
  // frame made final (in frame order) to `out`; out never gets more than
  // max_final_per_call() entries from one call, so a reserved vector does
  // not reallocate.
  Status Push(std::uint64_t seq, std::uint64_t segment, std::chrono::nanoseconds stream_time,
              std::span<const double> feature, std::vector<FrameScore>& out);

  // Ends the current segment (end of stream, camera restart, gap): every
  // pending frame becomes final.
  void EndSegment(std::vector<FrameScore>& out);

  std::size_t dim() const { return dim_; }
  std::size_t max_final_per_call() const { return pending_.size() + 1; }
  const ScorerCounters& counters() const { return counters_; }
  const MmdReference& reference() const { return reference_; }

 private:
  struct Pending {
    std::uint64_t seq = 0;
    std::uint64_t segment = 0;
    std::chrono::nanoseconds stream_time{0};
    std::int64_t pos = -1;  // position in the segment; -1 for a degenerate frame
    double num = 0;         // sum_j T_j w_p(i, j)
    double den = 0;         // sum_j w_p(i, j)
    int windows = 0;
    double dynamics = 0;
    bool has_dynamics = false;
    double mmd = 0;
    bool mmd_ready = false;
  };

  TemporalScorer() = default;
  Pending* FindPending(std::int64_t pos);
  void AddPending(const Pending& p);  // REQUIRES: the queue is not full
  // T of the window over positions [first, first + n) (all in the ring).
  double WindowTrace(std::int64_t first, std::size_t n);
  void ApplyWindow(std::int64_t first, std::size_t n, std::int64_t centre, bool only_uncovered);
  void EmitFinal(std::int64_t up_to_pos, std::uint64_t final_at, bool all,
                 std::vector<FrameScore>& out);
  FrameScore Finalise(const Pending& p, std::uint64_t final_at);

  config::ValuationConfig config_;
  std::size_t dim_ = 0;
  std::size_t w_ = 5, s_ = 2;
  std::vector<double> lambda_pow_;  // lambda^k, k in [0, w]
  std::vector<double> features_;    // ring of w unit features, row (pos % w)
  std::vector<double> gram_;        // w x w ring: gram_[(a % w) * w + (b % w)] = u_a . u_b
  std::vector<double> window_k_;    // w x w scratch: the window's K
  std::vector<double> chol_scratch_;
  std::vector<double> unit_;      // scratch: the pushed feature, normalised
  std::vector<Pending> pending_;  // circular queue, fixed capacity
  std::size_t pending_head_ = 0, pending_count_ = 0;

  std::int64_t pos_ = 0;  // next position in the current segment
  std::uint64_t segment_ = 0;
  bool in_segment_ = false;
  std::uint64_t last_seq_ = 0;
  std::uint64_t windows_in_segment_ = 0;
  double last_dynamics_ = 0;  // M of the segment's last scored pair

  MmdReference reference_;
  double ewma_tntk_ = 0, ewma_mmd_ = 0;
  bool have_ewma_tntk_ = false, have_ewma_mmd_ = false;
  ScorerCounters counters_;
};

}  // namespace framescope::valuation
