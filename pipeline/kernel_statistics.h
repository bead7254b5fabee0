// Kernel statistics across restarts (docs/valuation-notes.md, "Statistics
// across restarts"): the scorer's running mean and variance are saved in
// the store while the daemon runs (the valuation stage hands them to the
// spool stage, stage_links.h) and given to the next start's scorer, so that
// its first frames are standardised as the last run's were instead of
// settling again. Private to pipeline/; called once, before the threads.
#pragma once

#include <cstddef>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/store/store.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/temporal_scorer.h"

namespace framescope::pipeline::internal {

// Names the space the kernel features live in: the kernel, the backbone's
// model file (path, size and modification time, so that a new model is
// another space) with its input settings and output, and the width.
// Statistics are carried over only between equal names.
std::string KernelFeatureIdentity(const config::ValuationConfig& valuation,
                                  const valuation::Backbone& backbone, std::size_t kernel_dim);

// Gives `scorer` the statistics saved under `feature`, and says so in the
// journal. None saved (a first start), saved for another feature, or a row
// that does not decode: the scorer starts afresh and settles, with a notice
// for the last two. Only a failing read of the database is an error.
Status RestoreKernelStatistics(store::Store& store, const std::string& feature,
                               valuation::TemporalScorer& scorer);

}  // namespace framescope::pipeline::internal
