// Experience replay (docs/valuation.md, "Replay", paper section 6): the training set of
// phase p is the new phase's frames plus a replay share from phases i < p,
// split by weights gamma^(p-i), normalised.
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <vector>

namespace framescope::learning {

// Frames for each earlier phase 1..p-1 (element i-1 is phase i), summing to
// n_replay exactly: the real-valued shares n_replay * w_i / sum(w) rounded
// by largest remainder (ties to the more recent phase). p = 4, gamma = 0.7,
// n = 180: weights 0.343, 0.49, 0.7, shares 40.27, 57.53, 82.19 -> 40, 58, 82.
// Empty for p <= 1. REQUIRES: 0 < gamma, n_replay >= 0.
std::vector<int> ReplayCounts(int phase, double gamma, int n_replay);

// Replay frames to pair with n_new new ones so that they are `replay_share`
// of the whole set: round(n_new * share / (1 - share)). share 0.3, 126 new
// -> 54.
int ReplayTotal(int n_new, double replay_share);

struct ReplayCandidate {
  std::int64_t frame_id = 0;
  double value = 0;
};

// Draws `count` frames at random from the 2 * count highest-valued
// candidates (all of them when there are fewer): "at random from that
// phase's highest-valued frames". The pool is twice the draw so that two
// retrains of the same phases do not replay the same frames, while every
// frame drawn is in the phase's top half of that pool. Returns frame ids.
std::vector<std::int64_t> PickReplay(std::span<const ReplayCandidate> candidates, int count,
                                     std::mt19937_64& rng);

// The validation share of one phase's labelled frames, "drawn evenly":
// every k-th frame in capture order, k = 1 / share, starting at k / 2, so
// every part of the phase is represented. Returns indices into the phase's
// frames. share 0 -> none; share >= 1 -> all.
std::vector<std::size_t> EvenlySpaced(std::size_t n, double share);

}  // namespace framescope::learning
