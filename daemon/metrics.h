// The daemon's counters in the Prometheus text format (version 0.0.4), for
// node_exporter's textfile collector (metrics.textfile): written whole to a
// temporary file in the same directory and renamed over the old one, so the
// collector never reads half a file.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "framescope/base/status.h"

namespace framescope::daemon {

// `stats` is Service's stats object (counters, and "uplink" counters).
// Counters are framescope_<name>_total, levels (bytes held, means, maxima,
// pending) are gauges.
std::string PrometheusText(const nlohmann::json& stats);

Status WriteTextfile(const std::string& path, const std::string& text);

}  // namespace framescope::daemon
