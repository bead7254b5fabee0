// The daemon's counters in the Prometheus text exposition format (0.0.4),
// for node_exporter's textfile collector (metrics.textfile): every family
// with HELP and TYPE, base units (seconds, bytes), counters ending in
// _total, latencies as histograms, plus framescope_build_info and
// process_start_time_seconds. `promtool check metrics` passes it (a test
// runs it on a real daemon's file). Written whole to a temporary file in
// the same directory and renamed over the old one, so the collector never
// reads half a file.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "framescope/base/status.h"
#include "framescope/pipeline/counters.h"

namespace framescope::daemon {

using pipeline::Counters;

// What the exposition needs besides the counters.
struct MetricsContext {
  std::string version;               // framescoped's, for framescope_build_info
  double start_time_seconds = 0;     // Unix time the process started
  bool paused_by_operator = false;   // framescopectl pause
  std::string uplink_state = "off";  // off | ok | backing_off | circuit_open
};

// `stats` is Service's stats object (Counters::ToJson, and its "uplink"
// object); the histograms come from `counters`. Every key of `stats` is a
// known family or one the exposition replaces on purpose (lifetime means and
// maxima: the histograms say more); an unknown key is left out and named in
// a comment line, so a new counter without HELP text shows in the file.
std::string PrometheusText(const nlohmann::json& stats, const Counters& counters,
                           const MetricsContext& context);

Status WriteTextfile(const std::string& path, const std::string& text);

}  // namespace framescope::daemon
