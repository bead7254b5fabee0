// Selection under a budget (paper Eq. 1, docs/valuation.md, "Selection under a
// budget"). Every policy, FrameScope's and the baselines', sits behind one
// interface, so the daemon can run any of them and the evaluation can compare.
//
// Policies: block-topk (by value), threshold, random (each frame with
// probability rate), block-random (block-topk by a random key: exactly its
// count a block), periodic, and the detector baselines: density (block-topk
// by object count) and event (block-topk by objects appeared or
// disappeared). The block policies select the same ceil(rate * N) frames a
// block as block-topk, so they are compared at exactly the same rate.
//
// Protocol: Offer() each final frame in order; every offered frame receives
// exactly one Decision, now or later (block-topk decides a block's winners at
// the block's end). Flush() decides everything still held.
//
// Budgets compose with every policy: `rate` (the share of frames),
// `frames_per_hour` and `uplink_bytes_per_hour` (token buckets over stream
// time, each holding at most five minutes' worth). A frame is selected only
// if the policy wants it and every enabled budget allows it.
//
// block-topk (ranked by value) also keeps its picks more than
// selection.min_gap_frames frames apart where the block has room, and with
// selection.diversity = "logdet" takes them by a greedy log-determinant of
// their kernel features with the value as quality, and with
// selection.diversity = "strata" takes the best value in each of k strata of
// consecutive frames (docs/valuation-notes.md, "Selection"). With gap and
// logdet its picks depend only on the block's (value, seq, feature) triples,
// not on their order; with strata a frame's stratum is its position in the
// block. With selection.sampling = "softrank" (gap or logdet) it samples
// the block instead of taking its best: the r-th best value with weight
// r^-softrank_beta, by Gumbel keys from (selection.seed, seq), still
// independent of the order (docs/valuation-notes.md, "Selection"). With
// logdet, selection.logdet_objects_weight and logdet_changes_weight add
// what the on-vehicle head saw (Candidate::objects, object_changes) to the
// quality beside the value, from every frame of the block.
//
// Under a budget, block-topk holds only as many candidates as the picks the
// budget can grant in the block (from its tokens and the last block's stream
// span): P is then computed for that many picks instead of k. On a 30 fps
// camera at rate 0.1 with frames_per_hour = 360 a block can grant about one
// pick, and holding 150 candidates would JPEG-encode most frames for
// nothing. The picks are the same (best first, gap apart, as many as the
// budget grants), except with logdet, whose greedy choice sees fewer
// candidates.
//
// Memory: fixed at creation (block-topk: k = ceil(rate * block) candidates,
// also with strata,
// P = min(block, k (2 min_gap_frames + 1)) with suppression or logdet, and
// for logdet P x kernel_dim features and P x k factors; P = block with
// softrank or a detector weight, budget or not (a rank, or the head's
// view, needs the whole block); threshold:
// quantile_window values). Offer and Flush allocate nothing when
// `out` has capacity for max_decisions_per_call() more entries.
// Thread-safety: one thread per selector.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"

namespace framescope::valuation {

struct Candidate {
  std::uint64_t seq = 0;
  double value = 0;
  std::chrono::nanoseconds stream_time{0};
  std::uint64_t jpeg_bytes = 0;  // 0 when not known (offline scoring of features)
  bool eligible = true;          // false for degenerate frames: never selected
  // false while the scorer's kernel statistics are still settling
  // (FrameScore::settled): the value compares with its neighbours' but not
  // with later frames'. block-topk gives a block's unsettled frames their
  // share of its picks, one for each stratum of N / k frames that has one
  // (the best value there; held beside the pool, so max_held() is k more),
  // and the settled the rest by value; threshold never takes one; the
  // baselines ignore it.
  bool settled = true;
  // The on-vehicle detector's view (the event and density baselines): the
  // objects it found in this frame, and how many appeared or disappeared
  // since the frame it ran on before (learning::ObjectChanges). 0 when it
  // did not run.
  int objects = 0;
  int object_changes = 0;
  // The frame's kernel feature (FrameScore::kernel_feature), for
  // diversity = "logdet": read during Offer only (the selector copies it).
  // Empty, or another width than the selector's kernel_dim: the frame
  // counts as one that adds no diversity.
  std::span<const double> feature = {};
};

struct Decision {
  std::uint64_t seq = 0;
  bool selected = false;
};

class Budget {
 public:
  explicit Budget(const config::SelectionConfig& config);
  // True when every enabled bucket, refilled up to `now`, holds this frame.
  bool Allows(std::chrono::nanoseconds now, std::uint64_t bytes);
  // Takes this frame from the buckets. REQUIRES: Allows(now, bytes) just returned true.
  void Charge(std::uint64_t bytes);
  // Bytes that went up beyond what Charge counted (request headers, retries):
  // the byte bucket may go negative, and later frames wait for the refill.
  void ChargeBytes(std::uint64_t bytes);
  // Whether any bucket is enabled (frames_per_hour or uplink_bytes_per_hour).
  bool enabled() const { return frames_.enabled || bytes_.enabled; }
  // How many frames of `bytes` each the buckets could grant by `now + span`
  // if nothing else were charged: what a block starting at `now` and
  // lasting `span` of stream time can select at most. Changes nothing.
  std::size_t Grantable(std::chrono::nanoseconds now, std::chrono::nanoseconds span,
                        std::uint64_t bytes) const;

 private:
  struct Bucket {
    double per_ns = 0;  // refill rate
    double capacity = 0;
    double tokens = 0;
    bool enabled = false;
  };
  void Refill(Bucket& b, std::chrono::nanoseconds now) const;
  Bucket frames_, bytes_;
  std::chrono::nanoseconds last_{0};
  bool started_ = false;
};

class Selector {
 public:
  virtual ~Selector() = default;
  virtual void Offer(const Candidate& c, std::vector<Decision>& out) = 0;
  virtual void Flush(std::vector<Decision>& out) = 0;
  // How many frames the policy may hold undecided at once.
  virtual std::size_t max_held() const = 0;
  std::size_t max_decisions_per_call() const { return max_held() + 1; }
  // The uplink measured more bytes than the frames' JPEGs (see Budget::ChargeBytes).
  void ChargeUplinkBytes(std::uint64_t bytes) { budget().ChargeBytes(bytes); }

 protected:
  virtual Budget& budget() = 0;
};

// `kernel_dim`: the width of Candidate::feature; diversity = "logdet" needs it.
Result<std::unique_ptr<Selector>> MakeSelector(const config::SelectionConfig& config,
                                               std::size_t kernel_dim = 0);

}  // namespace framescope::valuation
