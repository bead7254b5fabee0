// Everything about a scenario that does not depend on the arm (method,
// rate, seed), computed once and shared by every arm:
//   - each segment's frames, features and maps (frame_cache.h);
//   - each phase split into the frames the vehicle streams and the frames
//     held out for validation (validation.share, in runs of chunk_frames);
//   - the oracle's labels of every streamed frame (what a selected frame is
//     labelled with: of the frame as sent, or before its condition, see
//     TrainLabels), and the ground truth of every held-out frame;
//   - the first head, trained on the source domain with the oracle's labels;
//   - the source domain's pooled features, the FL-MMD reference when the
//     scenario asks for it (scenario.reference = "source_domain");
//   - every streamed frame's value under the scenario's own valuation
//     config: what replay ranks by, so that variants differ only in what
//     they select.
// Thread-safety: read-only once built.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "framescope/evaluation/frame_cache.h"
#include "framescope/evaluation/labeler.h"
#include "framescope/evaluation/scenario.h"
#include "framescope/learning/head.h"
#include "framescope/valuation/mmd.h"

namespace framescope::evaluation {

// What the oracle labels a streamed frame from (framescope-eval run
// --labels; docs/evaluation.md, "What the oracle sees").
enum class TrainLabels {
  // The JPEG the vehicle sent, under the phase's condition: what a
  // labelling model on the fleet's server sees. The shipped reports' choice.
  kSent,
  // The same frame before the phase's condition (only its crop and flip),
  // as the held-out ground truth is labelled: an annotator who sees through
  // the weather. The bytes on the wire stay the sent JPEG's.
  kClean,
};
const char* TrainLabelsName(TrainLabels labels);  // "sent", "clean"

struct FrameRef {
  const PreparedSegment* segment = nullptr;
  std::size_t index = 0;         // frame in the segment
  std::uint64_t segment_id = 0;  // its camera segment: a run of streamed frames (1-based)
};

struct PreparedPhase {
  std::string name;
  std::vector<FrameRef> stream;            // in order
  std::vector<FrameLabels> stream_labels;  // per stream frame: the oracle's (TrainLabels)
  std::vector<FrameRef> validation;
  std::vector<std::vector<learning::Box>> truth;  // per validation frame, classes of interest
};

struct PreparedScenario {
  std::vector<std::unique_ptr<PreparedSegment>> segments;  // owns what FrameRefs point at
  std::vector<PreparedPhase> phases;
  learning::DetectionHead initial_head;
  std::string reference;               // scenario.reference
  std::vector<double> reference_rows;  // the source domain's unit rows, width dim
  std::size_t dim = 0;
  std::string truth_source;    // "oracle" or "dataset", as the report says
  std::string oracle_version;  // the oracle model that labelled
  double initial_head_seconds = 0;
  std::uint64_t pixel_seed = 0;             // PrepareOptions::pixel_seed
  TrainLabels labels = TrainLabels::kSent;  // PrepareOptions::labels
};

struct PrepareOptions {
  std::string cache_dir;
  std::string models_dir;
  LabelerOptions labeler;
  // Which draw of the noise and rain transforms (frame_cache.h): 0 is the
  // draw every shipped report uses; another value prepares the same
  // scenario's frames again under other noise, so a result can be checked
  // against redrawing the scenario (framescope-eval run --pixel-seed).
  std::uint64_t pixel_seed = 0;
  // What the oracle labels the streamed frames from. kClean labels each one
  // twice (the sent JPEG for the bytes, the clean one for the boxes).
  TrainLabels labels = TrainLabels::kSent;
};

// The FL-MMD reference an arm's scorer starts with: the source domain's
// rows (scenario.reference = "source_domain"), else what the daemon would
// load: valuation.mmd.profile, or an empty reservoir the stream fills with
// kernel features `dim` wide (prepared.dim, or the head's gradient's).
Result<valuation::MmdReference> MakeReference(const config::MmdConfig& mmd,
                                              const PreparedScenario& prepared, std::size_t dim);

Result<std::unique_ptr<PreparedScenario>> Prepare(const scenario::Scenario& scenario,
                                                  const PrepareOptions& options);

// Which of n frames are held out: runs of `chunk` frames, `share` of the
// runs, evenly spread (learning::EvenlySpaced over the runs).
std::vector<bool> HeldOut(std::size_t n, double share, std::size_t chunk);

// Trains `head` for `steps` steps on frames with these boxes, exactly as
// framescope-train does (targets, Adam, batch, seed), from cached maps.
struct TrainExample {
  learning::FeatureMapView map;
  int width = 0, height = 0;
  std::vector<learning::Box> boxes;
};
learning::DetectionHead TrainHead(learning::DetectionHead head,
                                  const std::vector<TrainExample>& examples,
                                  const config::LearningConfig& learning, std::int64_t steps,
                                  std::uint64_t seed);

}  // namespace framescope::evaluation
