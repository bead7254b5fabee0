#include "metrics.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <iterator>

#include "framescope/base/durable_file.h"
#include "framescope/base/prometheus.h"

namespace framescope::daemon {
namespace {

enum class Kind { kCounter, kGauge };

// One family: the stats key it comes from, its name, kind, help, and the
// factor to base units.
struct Family {
  const char* key;
  const char* name;
  Kind kind;
  const char* help;
  double scale = 1;
};

constexpr Family kFamilies[] = {
    {"frames_captured", "framescope_frames_captured_total", Kind::kCounter,
     "Frames read from the camera source."},
    {"frames_skipped_overrun", "framescope_frames_skipped_overrun_total", Kind::kCounter,
     "Frames skipped because valuation was behind the camera (no free frame slot)."},
    {"frames_skipped_score_every", "framescope_frames_skipped_score_every_total", Kind::kCounter,
     "Frames skipped on purpose (valuation.score_every)."},
    {"frames_corrupt", "framescope_frames_corrupt_total", Kind::kCounter,
     "Frames the source could not decode."},
    {"frames_dropped_by_driver", "framescope_frames_dropped_by_driver_total", Kind::kCounter,
     "Frames the V4L2 driver dropped (gaps in its sequence numbers)."},
    {"camera_lost", "framescope_camera_lost_total", Kind::kCounter,
     "Times the camera device went away."},
    {"camera_available", "framescope_camera_available", Kind::kGauge,
     "1 while the camera delivers frames."},
    {"frames_scored", "framescope_frames_scored_total", Kind::kCounter, "Frames valued."},
    {"frames_unvalued_at_stop", "framescope_frames_unvalued_at_stop_total", Kind::kCounter,
     "Frames still queued for valuation when the daemon stopped."},
    {"frames_degenerate", "framescope_frames_degenerate_total", Kind::kCounter,
     "Frames with a zero or non-finite feature, never selected."},
    {"frames_selected", "framescope_frames_selected_total", Kind::kCounter,
     "Selected frames stored durably."},
    {"frames_lost_to_pause", "framescope_frames_lost_to_pause_total", Kind::kCounter,
     "Frames selected while selection was paused, not stored."},
    {"spool_bytes", "framescope_spool_bytes", Kind::kGauge, "Bytes of JPEGs in the spool."},
    {"selection_paused_ms", "framescope_selection_paused_seconds_total", Kind::kCounter,
     "Time selection spent paused for a full quota or disk.", 1e-3},
    {"selection_paused", "framescope_selection_paused", Kind::kGauge,
     "1 while selection is paused for a full quota or disk."},
    {"disk_full", "framescope_disk_full", Kind::kGauge,
     "1 while the disk under store.dir is full."},
    {"reserve_held", "framescope_reserve_held", Kind::kGauge,
     "1 while store.reserve_bytes is held back for the database."},
    {"frames_evicted", "framescope_frames_evicted_total", Kind::kCounter,
     "Labelled frames evicted by retention."},
    {"frames_evicted_open_phase", "framescope_frames_evicted_open_phase_total", Kind::kCounter,
     "Labelled frames evicted before a retrain covered them (the quota is too small for "
     "learning.min_new_labels)."},
    {"evicted_bytes", "framescope_evicted_bytes_total", Kind::kCounter,
     "Bytes of JPEGs evicted by retention."},
    {"frames_retained", "framescope_frames_retained", Kind::kGauge,
     "Labelled frames retention keeps for learning."},
    {"retained_bytes", "framescope_retained_bytes", Kind::kGauge,
     "Bytes of the frames retention keeps for learning."},
    {"frames_pending", "framescope_frames_pending", Kind::kGauge,
     "Frames waiting for labels (pending or uploading)."},
    {"oldest_pending_age_s", "framescope_oldest_pending_age_seconds", Kind::kGauge,
     "Age of the oldest frame waiting for labels (0: none)."},
    {"source_ended", "framescope_source_ended", Kind::kGauge,
     "1 once a file source has ended (camera.at_end = idle)."},
    {"frames_detected", "framescope_frames_detected_total", Kind::kCounter,
     "Frames the on-vehicle detector ran on."},
    {"objects_detected", "framescope_objects_detected_total", Kind::kCounter,
     "Objects the on-vehicle detector found."},
    {"detector_model_version", "framescope_detector_model_version", Kind::kGauge,
     "Model version the on-vehicle detector ran last (0: none)."},
    {"uploads_ok", "framescope_uploads_ok_total", Kind::kCounter,
     "Upload requests the oracle answered."},
    {"uploads_failed", "framescope_uploads_failed_total", Kind::kCounter,
     "Upload requests that failed (retried)."},
    {"frames_labeled", "framescope_frames_labeled_total", Kind::kCounter,
     "Frames labelled by the oracle."},
    {"frames_rejected", "framescope_frames_rejected_total", Kind::kCounter,
     "Frames the oracle refused for good."},
    {"labels", "framescope_labels_total", Kind::kCounter, "Labels stored."},
    {"uplink_bytes_up", "framescope_uplink_sent_bytes_total", Kind::kCounter,
     "Bytes sent to the oracle, HTTP headers included."},
    {"uplink_bytes_down", "framescope_uplink_received_bytes_total", Kind::kCounter,
     "Bytes received from the oracle, HTTP headers included."},
};

// Keys the histograms below replace.
constexpr const char* kReplaced[] = {"capture_to_score_ms_mean",   "capture_to_score_ms_max",
                                     "score_to_durable_ms_mean",   "score_to_durable_ms_max",
                                     "capture_to_durable_ms_mean", "capture_to_durable_ms_max"};

const Family* Find(const std::string& key) {
  for (const Family& f : kFamilies)
    if (key == f.key) return &f;
  return nullptr;
}

void Append(std::string& out, const std::string& key, const nlohmann::json& v) {
  if (std::find(std::begin(kReplaced), std::end(kReplaced), key) != std::end(kReplaced)) return;
  const Family* f = Find(key);
  if (!f) {
    out += "# framescoped: no metric family for stats key '" + key + "'\n";
    return;
  }
  double value = 0;
  if (v.is_boolean())
    value = v.get<bool>() ? 1 : 0;
  else if (v.is_number())
    value = v.get<double>() * f->scale;
  else
    return;
  prometheus::AppendHeader(out, f->name, f->kind == Kind::kCounter ? "counter" : "gauge", f->help);
  out += f->name;
  out += ' ';
  out += v.is_number_unsigned() && f->scale == 1 ? v.dump() : prometheus::Number(value);
  out += '\n';
}

void AppendHistogram(std::string& out, const char* name, const char* help,
                     const prometheus::LatencyHistogram& h) {
  prometheus::AppendHeader(out, name, "histogram", help);
  prometheus::AppendHistogram(out, name, "", h);
}

}  // namespace

std::string PrometheusText(const nlohmann::json& stats, const Counters& counters,
                           const MetricsContext& context) {
  std::string out;
  for (const auto& [k, v] : stats.items())
    if (!v.is_object()) Append(out, k, v);
  if (auto u = stats.find("uplink"); u != stats.end() && u->is_object())
    for (const auto& [k, v] : u->items()) Append(out, k, v);
  AppendHistogram(out, "framescope_capture_to_score_seconds",
                  "From capture to the frame's final value.", counters.capture_to_score);
  AppendHistogram(out, "framescope_score_to_durable_seconds",
                  "From a selected frame's value to its JPEG and row on disk.",
                  counters.score_to_durable);
  AppendHistogram(out, "framescope_capture_to_durable_seconds",
                  "From capture to a selected frame on disk (block-topk holds frames to the end "
                  "of their block).",
                  counters.capture_to_durable);
  prometheus::AppendHeader(out, "framescope_paused_by_operator", "gauge",
                           "1 while selection is paused by the operator (framescopectl pause).");
  out += std::string("framescope_paused_by_operator ") + (context.paused_by_operator ? "1" : "0") +
         "\n";
  prometheus::AppendHeader(
      out, "framescope_uplink_state", "gauge",
      "The uplink's state: 1 for the current one (off, ok, backing_off, circuit_open).");
  for (const char* state : {"off", "ok", "backing_off", "circuit_open"})
    out += std::string("framescope_uplink_state{state=\"") + state + "\"} " +
           (context.uplink_state == state ? "1" : "0") + "\n";
  prometheus::AppendHeader(out, "framescope_build_info", "gauge",
                           "framescoped's version, as a label; always 1.");
  out += "framescope_build_info{version=\"" + prometheus::LabelValue(context.version) + "\"} 1\n";
  prometheus::AppendHeader(out, "process_start_time_seconds", "gauge",
                           "Start time of the process since the Unix epoch, in seconds.");
  out += "process_start_time_seconds " + prometheus::Number(context.start_time_seconds) + "\n";
  return out;
}

Status WriteTextfile(const std::string& path, const std::string& text) {
  // 0644 whatever the umask (the unit's UMask=0027): node_exporter runs as
  // another user, and counters are not secret. Not fsynced: it is
  // rewritten every metrics.interval_ms. The temporary file is ".NAME.tmp",
  // which node_exporter's textfile collector skips (it reads *.prom).
  return WriteFileAtomically(path, text, FileAccess::kWorldReadable)
      .WithContext("metrics.textfile = \"" + path + "\"");
}

}  // namespace framescope::daemon
