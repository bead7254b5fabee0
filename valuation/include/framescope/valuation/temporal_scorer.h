// The streaming FrameScope score of docs/valuation.md: scene dynamics, windows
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
// Kernel features (valuation.features, docs/valuation-notes.md "Kernel
// features"): "standardised" centres and scales each unit feature by running
// per-dimension means and variances of the frames before it (an EWMA over
// about standardise_frames frames, the mean over centre_frames when that is
// set; 2 d doubles) and normalises the result,
// so that unrelated frames are near orthogonal and the window kernel is not
// rank one; "raw" uses the unit feature as it is. The FL-MMD reference sees
// the same kernel features when it is "rolling", the unit features when it
// is a profile or "first" (their rows are kept in that space).
//
// Settling (docs/valuation-notes.md, "Settling"): the first frames of a
// scorer's life are standardised with the statistics of only a few frames
// before them; until settle_frames frames stand behind every frame of a
// frame's windows, its score is marked settled = false and left out of
// kappa's block means; the selectors do not rank it against settled values
// (Candidate::settled).
// The statistics can be carried over: CopyStatistics and RestoreStatistics
// let the daemon save them and start its next scorer where this one stopped
// (docs/valuation-notes.md, "Statistics across restarts"); a scorer that is
// given none settles again.
//
// kappa = "auto" with kappa_update = "block": one kappa for every frame of a
// selection block of `kappa_block_frames` final frames (counted as the
// selector counts its offers), taken from the block before: mean(MMD) /
// mean(TNTK) when that block had FL-MMD, else 1 / mean(TNTK) and no FL-MMD
// term; the first block ranks by TNTK alone (kappa = eps, no FL-MMD). A
// block's ranking then does not depend on the order its frames arrived in.
// RestartBlock() starts a new block now (a new selector).
//
// Segments: a frame with a new segment id ends the previous segment first.
// At a segment's end, frames whose windows cannot close are scored with the
// windows that did; a frame that no closed window covers is scored with one
// trailing window of the segment's last min(w, length) frames (so a segment
// shorter than w forms one partial window, as docs/valuation-notes.md says).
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

// The running per-dimension statistics that standardise kernel features:
// `frames` frames stand behind them. The vectors have the scorer's width.
struct KernelStatistics {
  std::uint64_t frames = 0;
  std::vector<double> mean, var;
};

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
  // `dim` is the feature width d; `reference` the FL-MMD reference (moved
  // in); `kappa_block_frames` the selector's block (selection.block_frames).
  static Result<TemporalScorer> Create(const config::ValuationConfig& config, std::size_t dim,
                                       MmdReference reference, std::int64_t kappa_block_frames);

  // REQUIRES: feature.size() == dim(); seq increases. Appends the scores this
  // frame made final (in frame order) to `out`; out never gets more than
  // max_final_per_call() entries from one call, so a reserved vector does
  // not reallocate. Their kernel_feature spans stay valid until the next
  // Push or EndSegment.
  Status Push(std::uint64_t seq, std::uint64_t segment, std::chrono::nanoseconds stream_time,
              std::span<const double> feature, std::vector<FrameScore>& out);

  // Ends the current segment (end of stream, camera restart, gap): every
  // pending frame becomes final.
  void EndSegment(std::vector<FrameScore>& out);

  // kappa_update = "block": the next final frame starts a new block, with
  // the kappa of the frames since the last block start.
  void RestartBlock();

  // features = "standardised": the statistics the next frame is
  // standardised with. `out`'s vectors are resized to dim() (no allocation
  // once they have that size). False, and `out` untouched, for "raw".
  bool CopyStatistics(KernelStatistics& out) const;

  // Starts this scorer with statistics another scorer of the same kernel
  // feature gathered (a restart): the next frames are standardised with
  // them, and settled once `saved.frames` covers settle_frames. Errors, and
  // no change: a scorer that has pushed a frame, features = "raw", a width
  // other than dim(), a mean that is not finite or a variance that is not
  // finite and >= 0, zero frames.
  Status RestoreStatistics(const KernelStatistics& saved);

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
    bool settled = true;
    double misfit = 0;
  };

  TemporalScorer() = default;
  Pending* FindPending(std::int64_t pos);
  // REQUIRES: the queue is not full. `kernel`: the frame's kernel feature
  // (dim_ doubles), or null for a degenerate frame.
  void AddPending(const Pending& p, const double* kernel);
  void EndSegmentNow(std::vector<FrameScore>& out);  // EndSegment, within a call
  // T of the window over positions [first, first + n) (all in the ring).
  double WindowTrace(std::int64_t first, std::size_t n);
  void ApplyWindow(std::int64_t first, std::size_t n, std::int64_t centre, bool only_uncovered);
  void EmitFinal(std::int64_t up_to_pos, std::uint64_t final_at, bool all,
                 std::vector<FrameScore>& out);
  FrameScore Finalise(const Pending& p, std::uint64_t final_at);
  // The kernel feature of the unit feature in unit_, into kernel_ (unit_
  // itself for "raw", or when the frame is the running mean); updates the
  // running statistics.
  // Returns the mean over dimensions of the squared standardised feature
  // before it is made unit (FrameScore::misfit).
  double KernelFeature();
  void CountFinal(const FrameScore& f);

  config::ValuationConfig config_;
  bool standardise_ = true;      // features = "standardised"
  bool kappa_per_block_ = true;  // kappa_update = "block"
  std::size_t dim_ = 0;
  std::size_t w_ = 5, s_ = 2;
  std::vector<double> lambda_pow_;  // lambda^k, k in [0, w]
  std::vector<double> features_;    // ring of w unit features, row (pos % w)
  std::vector<double> gram_;        // w x w ring: gram_[(a % w) * w + (b % w)] = u_a . u_b
  std::vector<double> window_k_;    // w x w scratch: the window's K
  std::vector<double> chol_scratch_;
  std::vector<double> unit_;        // scratch: the pushed feature, normalised
  std::vector<double> kernel_;      // scratch: its kernel feature (unit)
  std::vector<double> mean_, var_;  // running per-dimension statistics of unit features
  std::uint64_t standardised_ = 0;  // frames in them
  std::vector<Pending> pending_;    // circular queue, fixed capacity
  std::size_t pending_head_ = 0, pending_count_ = 0;
  std::vector<double> pending_kernel_;  // pending_.size() x dim_: row k is pending_[k]'s
  // The kernel features of the scores one Push or EndSegment emitted
  // (max_final_per_call() x dim_): FrameScore::kernel_feature points here,
  // since a freed pending row may be taken again within the same call.
  std::vector<double> emitted_kernel_;
  std::size_t emitted_ = 0;

  std::int64_t pos_ = 0;  // next position in the current segment
  std::uint64_t segment_ = 0;
  bool in_segment_ = false;
  std::uint64_t last_seq_ = 0;
  std::uint64_t windows_in_segment_ = 0;
  double last_dynamics_ = 0;  // M of the segment's last scored pair

  MmdReference reference_;
  double ewma_tntk_ = 0, ewma_mmd_ = 0;
  bool have_ewma_tntk_ = false, have_ewma_mmd_ = false;

  // kappa_update = "block": the running block and the kappa it uses.
  struct BlockSums {
    double tntk = 0, mmd = 0;
    std::uint64_t frames = 0, mmd_frames = 0;
  };
  std::int64_t kappa_block_frames_ = 0;
  std::int64_t finals_in_block_ = 0;
  BlockSums block_;
  double block_kappa_ = 0;
  bool block_mmd_ = false;  // the FL-MMD term is in this block's value
  ScorerCounters counters_;
};

}  // namespace framescope::valuation
