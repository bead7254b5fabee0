// results.csv: one row per scenario, method, rate, seed and phase
// (docs/evaluation.md names every column). Written by `run`, read back by
// `merge` and the report, so rows from many machines can be joined.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::evaluation {

struct ResultRow {
  std::string scenario;
  std::string method;
  double rate = 0;
  std::int64_t seed = 0;
  int phase = 0;  // 1-based
  std::string phase_name;
  std::int64_t frames_streamed = 0;  // this phase's frames the arm saw
  std::int64_t frames_selected = 0;
  std::int64_t train_frames = 0;  // the retrain's set: new plus replay
  std::int64_t replay_frames = 0;
  std::map<std::string, double> ap50;  // class name -> AP@50 on every held-out frame; NaN: no truth
  double map50 = 0;                    // their mean (every phase's held-out frames)
  double map50_phase = 0;              // mean AP@50 on this phase's held-out frames
  double map50_seen = 0;               // on the held-out frames of phases 1..phase
  // Measured bytes on the wire, this phase. On-vehicle selection: the
  // selected JPEGs up, their labels down. Filter-on-cloud: every streamed
  // frame up, the selected frames' labels down. Train-on-cloud: every frame
  // up, the retrained head down.
  std::int64_t bytes_up = 0, bytes_down = 0;
  std::int64_t filter_cloud_bytes_up = 0, filter_cloud_bytes_down = 0;
  std::int64_t train_cloud_bytes_up = 0, train_cloud_bytes_down = 0;
  double train_s = 0;           // the retrain's wall time (cached features)
  std::string stream_digest;    // of the features the arm consumed this phase
  std::string selected_digest;  // of the frames it selected
  // Diagnostics of the selection (docs/evaluation.md, "Diagnostics"); NaN
  // where there is nothing to measure. Frames are neighbours when they are
  // consecutive frames of the same footage.
  std::int64_t pick_run_max = 0;        // longest run of consecutive picked frames
  double pick_near_share = 0;           // picks with another pick within 2 frames
  double heldout_pick_distance = 0;     // mean frames from a held-out frame to the nearest pick
  double mmd_cv = 0;                    // FL-MMD's sd / mean over the phase's frames that have it
  double kappa_min = 0, kappa_max = 0;  // the kappa the phase's values used
  double tntk_median = 0;               // median TNTK of the phase's frames
  // What the picks' training labels hold, boxes of the scenario's classes
  // (added 2026-12-24: NaN in a results.csv from before, which lacks them).
  double pick_boxes_mean = 0;   // boxes a pick
  double pick_empty_share = 0;  // picks whose labels hold none
};

// `classes`: the class names, in column order.
std::string CsvHeader(const std::vector<std::string>& classes);
std::string CsvLine(const ResultRow& row, const std::vector<std::string>& classes);
Status WriteResults(const std::string& path, const std::vector<ResultRow>& rows,
                    const std::vector<std::string>& classes);
// Reads a results.csv; `classes` gets its class columns. Errors name the
// file, line and column.
Result<std::vector<ResultRow>> ReadResults(const std::string& path,
                                           std::vector<std::string>& classes);

// COCO class names for the detector's ids ("class17" for an unnamed one).
std::string ClassName(int class_id);

}  // namespace framescope::evaluation
