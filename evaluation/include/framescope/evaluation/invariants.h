// The harness's own invariants over a run's results (every arm streamed the
// same frames, each phase selected at its rate, the 100% arm the same for
// every method): the report prints them and the test suite checks them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "framescope/evaluation/results.h"

namespace framescope::evaluation {

// One line each, "ok: ..." or "VIOLATED: ...". `block_frames`: the
// scenario's selection.block_frames.
std::vector<std::string> CheckInvariants(const std::vector<ResultRow>& rows,
                                         std::int64_t block_frames);

}  // namespace framescope::evaluation
