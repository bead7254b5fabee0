#include "framescope/evaluation/prepared_scenario.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <unordered_map>

#include "framescope/learning/replay.h"
#include "framescope/learning/targets.h"
#include "framescope/learning/trainer.h"
#include "framescope/valuation/reference_loader.h"

namespace framescope::evaluation {
namespace {

std::vector<int> Classes(const config::LearningConfig& l) {
  return std::vector<int>(l.classes.begin(), l.classes.end());
}

std::vector<learning::Box> OfClasses(const std::vector<learning::Box>& boxes,
                                     const std::vector<int>& classes) {
  std::vector<learning::Box> out;
  for (const auto& b : boxes)
    if (std::find(classes.begin(), classes.end(), b.class_id) != classes.end()) out.push_back(b);
  return out;
}

void Say(const std::string& line) {
  std::fprintf(stderr, "framescope-eval: %s\n", line.c_str());
}

// The oracle's labels of `frames` as they were before their phase's
// condition (PreparedSegment::TruthJpeg: only the crop and flip applied);
// `what` names them in the progress line.
Result<std::vector<FrameLabels>> LabelBeforeCondition(Labeler& labeler,
                                                      const std::vector<FrameRef>& frames,
                                                      const std::string& what) {
  std::vector<std::string> paths;
  paths.reserve(frames.size());
  for (const auto& f : frames) paths.push_back(f.segment->TruthJpeg(f.index));
  Say("labelling " + std::to_string(paths.size()) + " " + what);
  Progress progress;
  return labeler.Label(paths, progress);
}

}  // namespace

const char* TrainLabelsName(TrainLabels labels) {
  return labels == TrainLabels::kClean ? "clean" : "sent";
}

std::vector<bool> HeldOut(std::size_t n, double share, std::size_t chunk) {
  std::vector<bool> held(n, false);
  chunk = std::max<std::size_t>(1, chunk);
  const std::size_t runs = (n + chunk - 1) / chunk;
  for (std::size_t r : learning::EvenlySpaced(runs, share))
    for (std::size_t i = r * chunk; i < std::min(n, (r + 1) * chunk); ++i) held[i] = true;
  return held;
}

Result<valuation::MmdReference> MakeReference(const config::MmdConfig& mmd,
                                              const PreparedScenario& prepared, std::size_t dim) {
  if (prepared.reference == "source_domain") {
    FS_ASSIGN_OR_RETURN(auto rows,
                        valuation::ReferenceSet::FromRows(prepared.reference_rows, prepared.dim));
    return valuation::MmdReference::FromProfile(mmd, rows);
  }
  return valuation::LoadReference(mmd, "", dim);
}

learning::DetectionHead TrainHead(learning::DetectionHead head,
                                  const std::vector<TrainExample>& examples,
                                  const config::LearningConfig& learning, std::int64_t steps,
                                  std::uint64_t seed) {
  if (examples.empty()) return head;
  std::vector<learning::Targets> targets;
  targets.reserve(examples.size());
  std::vector<learning::Example> batch;
  batch.reserve(examples.size());
  for (const auto& e : examples)
    targets.push_back(
        learning::EncodeTargets(e.boxes, head, e.map.width, e.map.height, e.width, e.height));
  for (std::size_t i = 0; i < examples.size(); ++i) batch.push_back({examples[i].map, &targets[i]});
  learning::TrainOptions options;
  options.learning_rate = static_cast<float>(learning.learning_rate);
  options.batch = static_cast<int>(learning.batch);
  options.negative_cells = static_cast<int>(learning.negative_cells);
  options.seed = seed;
  learning::HeadTrainer trainer(std::move(head), options);
  while (trainer.step() < steps) trainer.Step(batch);
  learning::DetectionHead out = trainer.head();
  out.Fold();
  return out;
}

Result<std::unique_ptr<PreparedScenario>> Prepare(const scenario::Scenario& sc,
                                                  const PrepareOptions& options) {
  const config::Config& config = sc.config;
  auto backbone = valuation::Backbone::Load(config.valuation.backbone, options.models_dir);
  if (!backbone.ok()) return backbone.status();
  Labeler labeler(options.labeler, options.cache_dir);
  const std::vector<int> classes = Classes(config.learning);
  // The first head starts from learning.head when the scenario's config
  // names one (the pretrained CenterNet head): its map output is then what
  // every segment caches for the heads, and the source domain fine-tunes it.
  std::optional<learning::DetectionHead> start;
  if (!config.learning.head.empty()) {
    const std::string dir = valuation::ResolveModelPath(config.learning.head, options.models_dir);
    auto loaded = learning::DetectionHead::Load(dir + "/head.json");
    if (!loaded.ok())
      return InvalidArgument(sc.path + ": learning.head: " + loaded.status().message());
    auto narrowed = loaded->WithClasses(classes);
    if (!narrowed.ok())
      return InvalidArgument(sc.path + ": learning.head '" + dir +
                             "': " + narrowed.status().message());
    const auto& b = config.valuation.backbone;
    if (narrowed->backbone().input_width != b.input_width ||
        narrowed->backbone().input_height != b.input_height)
      return InvalidArgument(sc.path + ": learning.head '" + dir + "' was made for input " +
                             std::to_string(narrowed->backbone().input_width) + "x" +
                             std::to_string(narrowed->backbone().input_height) +
                             ", the backbone runs at " + std::to_string(b.input_width) + "x" +
                             std::to_string(b.input_height));
    if (Status s = backbone->SetMapOutput(narrowed->backbone().output); !s.ok())
      return InvalidArgument(sc.path + ": learning.head '" + dir + "': " + s.message());
    start = std::move(narrowed).value();
  }
  auto out = std::make_unique<PreparedScenario>();
  out->dim = backbone->dim();
  out->truth_source = sc.validation.ground_truth;
  out->reference = sc.reference;
  out->pixel_seed = options.pixel_seed;
  out->labels = options.labels;

  std::unordered_map<const PreparedSegment*, const scenario::Segment*> spec_of;
  auto prepare = [&](const scenario::Segment& seg) -> Result<const PreparedSegment*> {
    Say("preparing " + seg.label);
    Progress progress;
    auto p = PrepareSegment(seg, config, options.models_dir, *backbone, options.cache_dir,
                            options.pixel_seed, progress);
    if (!p.ok()) return p.status();
    out->segments.push_back(std::move(*p));
    return out->segments.back().get();
  };

  // The source domain: the first head and the FL-MMD reference.
  std::vector<FrameRef> source_frames;
  for (const auto& seg : sc.source_domain.segments) {
    FS_ASSIGN_OR_RETURN(auto p, prepare(seg));
    for (std::size_t i = 0; i < (p)->frames; i += static_cast<std::size_t>(sc.source_domain.every))
      source_frames.push_back({p, i, 0});
  }
  if (source_frames.size() < 5)
    return InvalidArgument(sc.path + ": source_domain gives " +
                           std::to_string(source_frames.size()) +
                           " frames; the first head needs at least 5");
  std::vector<std::string> paths;
  for (const auto& f : source_frames) paths.push_back(f.segment->Jpeg(f.index));
  Say("labelling " + std::to_string(paths.size()) + " source-domain frames");
  Progress label_progress;
  FS_ASSIGN_OR_RETURN(auto source_labels, labeler.Label(paths, label_progress));
  {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<learning::FeatureMapView> views;
    std::vector<TrainExample> examples;
    for (std::size_t i = 0; i < source_frames.size(); ++i) {
      const auto& f = source_frames[i];
      views.push_back(f.segment->Map(f.index));
      examples.push_back({f.segment->Map(f.index), f.segment->width, f.segment->height,
                          OfClasses((source_labels)[i].boxes, classes)});
    }
    const auto& b = config.valuation.backbone;
    learning::BackboneInfo info{b.model, b.output, static_cast<int>(b.input_width),
                                static_cast<int>(b.input_height)};
    out->initial_head =
        TrainHead(start ? *start : learning::DetectionHead::FreshFromMaps(classes, views, info),
                  examples, config.learning, sc.source_domain.steps, 1);
    out->initial_head_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The reference: at most mmd.reservoir of the source frames, evenly spread.
    const std::size_t n_ref = std::min<std::size_t>(
        source_frames.size(), static_cast<std::size_t>(config.valuation.mmd.reservoir));
    for (std::size_t k = 0; k < n_ref; ++k) {
      const auto& f = source_frames[k * source_frames.size() / n_ref];
      const auto row = f.segment->Pooled(f.index);
      double norm = 0;
      for (float x : row) norm += static_cast<double>(x) * static_cast<double>(x);
      norm = std::sqrt(norm);
      if (!(norm > 0) || !std::isfinite(norm)) continue;
      for (float x : row) out->reference_rows.push_back(static_cast<double>(x) / norm);
    }
  }

  // The phases. Held out: a share of each phase's frames, or separate
  // recordings ([[validation.segment]], BDD100K's held-out records).
  const bool separate = !sc.validation.segments.empty();
  std::uint64_t segment_id = 0;  // camera segments, scenario-wide
  for (const auto& phase : sc.phases) {
    PreparedPhase pp;
    pp.name = phase.name;
    std::vector<FrameRef> all;
    for (const auto& seg : phase.segments) {
      FS_ASSIGN_OR_RETURN(auto p, prepare(seg));
      spec_of[p] = &seg;
      for (std::size_t i = 0; i < (p)->frames; ++i) all.push_back({p, i, 0});
    }
    const auto held = separate ? std::vector<bool>(all.size(), false)
                               : HeldOut(all.size(), sc.validation.share,
                                         static_cast<std::size_t>(sc.validation.chunk_frames));
    // A held-out run cuts the stream: the frames on either side are a camera
    // segment each, as a gap in a camera's stream ends its segment.
    for (std::size_t i = 0; i < all.size(); ++i) {
      if (held[i]) {
        pp.validation.push_back(all[i]);
        continue;
      }
      if (i == 0 || held[i - 1] || all[i - 1].segment != all[i].segment) ++segment_id;
      all[i].segment_id = segment_id;
      pp.stream.push_back(all[i]);
    }
    if (pp.stream.empty() || (!separate && pp.validation.empty()))
      return InvalidArgument(sc.path + ": phase '" + phase.name + "' has " +
                             std::to_string(all.size()) +
                             " frames: too few to both stream and hold out (validation.share, "
                             "validation.chunk_frames)");
    paths.clear();
    for (const auto& f : pp.stream) paths.push_back(f.segment->Jpeg(f.index));
    Say("labelling " + std::to_string(paths.size()) + " frames of phase '" + phase.name + "'");
    Progress stream_progress;
    FS_ASSIGN_OR_RETURN(auto labels, labeler.Label(paths, stream_progress));
    if (options.labels == TrainLabels::kClean) {
      // The boxes of the frame before its condition; the uplink stays the
      // sent JPEG's, the downlink is the reply that carried these boxes.
      FS_ASSIGN_OR_RETURN(auto clean,
                          LabelBeforeCondition(labeler, pp.stream,
                                               "frames of phase '" + phase.name +
                                                   "' before its condition (--labels clean)"));
      for (std::size_t i = 0; i < labels.size(); ++i) {
        labels[i].boxes = std::move(clean[i].boxes);
        labels[i].bytes_down = clean[i].bytes_down;
      }
    }
    pp.stream_labels = std::move(labels);
    out->phases.push_back(std::move(pp));
  }
  for (const auto& vs : sc.validation.segments) {
    FS_ASSIGN_OR_RETURN(auto p, prepare(vs.segment));
    spec_of[p] = &vs.segment;
    auto& phase = out->phases.at(static_cast<std::size_t>(vs.phase - 1));
    for (std::size_t i = 0; i < (p)->frames; ++i) phase.validation.push_back({p, i, 0});
  }

  // Ground truth of every held-out frame.
  std::size_t held_frames = 0;
  for (auto& pp : out->phases) {
    held_frames += pp.validation.size();
    if (sc.validation.ground_truth == "oracle") {
      FS_ASSIGN_OR_RETURN(auto truth, LabelBeforeCondition(labeler, pp.validation,
                                                           "held-out frames of phase '" + pp.name +
                                                               "' (ground truth)"));
      for (const auto& t : truth) pp.truth.push_back(OfClasses(t.boxes, classes));
      continue;
    }
    for (const auto& f : pp.validation) {
      // The dataset's boxes of this frame (its index in the source).
      const scenario::Segment& spec = *spec_of.at(f.segment);
      const auto index = spec.frames.first + static_cast<std::int64_t>(f.index);
      std::vector<learning::Box> boxes;
      for (const auto& t : spec.truth)
        if (t.frame == index)
          for (const Box& b : t.boxes) boxes.push_back(b);  // score 1, as the loader sets it
      pp.truth.push_back(OfClasses(boxes, classes));
    }
  }
  if (held_frames == 0) return InvalidArgument(sc.path + ": no held-out frames to validate on");
  out->oracle_version = labeler.oracle_version();

  return out;
}

}  // namespace framescope::evaluation
