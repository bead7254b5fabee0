// What valuation says about one frame: the value and every component of it,
// so a selection can be explained from the journal and the store.
#pragma once

#include <chrono>
#include <cstdint>
#include <span>

namespace framescope::valuation {

struct FrameScore {
  std::uint64_t seq = 0;
  std::uint64_t segment = 0;
  std::chrono::nanoseconds stream_time{0};
  double tntk = 0;  // TNTK_i after aggregation (docs/valuation.md), in the configured dynamics mode
  double dynamics = 0;  // M_i = 1 - cos(u_i, u_{i+1})
  double w_s = 1;       // scene dynamics weight
  double mmd = 0;       // FL-MMD d_i; 0 while the reference set is still being collected
  bool mmd_ready = false;
  double kappa = 0;  // the kappa this value was computed with
  double value = 0;  // v_i = -(kappa * TNTK_i + mu * d_i)
  // The FL-MMD term is in value (kappa_update = "block": not in a block whose
  // block before had no FL-MMD; otherwise whenever mmd_ready).
  bool mmd_in_value = false;
  // false while the kernel's running statistics were still settling for a
  // frame of this one's windows (valuation.settle_frames; features =
  // "standardised"): statistics of a few frames amplify what little has
  // varied, so such a frame's windows look diverse and its TNTK is low on
  // another scale than later frames'. Also false, when
  // valuation.settle_misfit is set, for a frame whose misfit (below) is
  // above it: its TNTK is high on another scale. Not counted in kappa's
  // block means; block-topk gives such frames their stretch's share of
  // picks by strata (Candidate::settled).
  bool settled = true;
  // How badly the running statistics describe this frame ("misfit"): the
  // mean over dimensions of its squared standardised feature, before it is
  // made unit. About 1 (a little less: the variance floor) when the frame
  // is like the frames the statistics came from; far above 1 after a change
  // of condition or scene they have not caught up with, when every
  // dimension is off by one shift and the window kernel is near rank one
  // again. 0 for raw features and for a scorer's first frame. Above
  // valuation.settle_misfit (when set) the frame is not settled.
  double misfit = 0;
  int windows = 0;             // windows aggregated into tntk
  std::uint64_t final_at = 0;  // seq of the frame whose arrival made this score final
  // A zero or non-finite feature (black frame, decode error): never selected,
  // kept out of every window. Its other fields are 0.
  bool degenerate = false;
  // The frame's kernel feature (unit, the window kernel's space), for a
  // selector that weighs diversity. Points into the scorer: valid until its
  // next Push or EndSegment. Empty for a degenerate frame.
  std::span<const double> kernel_feature = {};
};

}  // namespace framescope::valuation
