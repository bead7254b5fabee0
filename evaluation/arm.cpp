#include "framescope/evaluation/arm.h"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <sstream>
#include <unordered_map>

#include "framescope/base/durable_file.h"
#include "framescope/learning/detection_cadence.h"
#include "framescope/learning/head_gradient.h"
#include "framescope/learning/training_set.h"
#include "framescope/learning/validation.h"
#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"

namespace framescope::evaluation {
namespace {

// FNV-1a, 64 bits: a digest to compare arms by, not a security measure.
class Digest {
 public:
  void Add(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h_ = (h_ ^ b[i]) * 1099511628211ULL;
  }
  std::string Hex() const {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h_));
    return buf;
  }

 private:
  std::uint64_t h_ = 1469598103934665603ULL;
};

std::int64_t FrameId(int phase, std::size_t index) {
  return static_cast<std::int64_t>(phase) * 10'000'000 + static_cast<std::int64_t>(index);
}

std::int64_t FileSize(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? static_cast<std::int64_t>(st.st_size) : 0;
}

// How many boxes of `classes` a stream frame's training labels hold: what
// the head would learn from it if picked.
std::int64_t LabelledBoxes(const PreparedPhase& pp, std::size_t i,
                           const std::vector<int>& classes) {
  const auto& boxes = pp.stream_labels[i].boxes;
  return std::count_if(boxes.begin(), boxes.end(), [&](const learning::Box& b) {
    return std::find(classes.begin(), classes.end(), b.class_id) != classes.end();
  });
}

// What explains a selection (docs/evaluation.md, "Diagnostics"): how the
// picks cluster, how far held-out frames are from them, what their labels
// hold, and the value's components over the phase.
class Diagnostics {
 public:
  void Add(const valuation::FrameScore& s) {
    if (s.degenerate) return;
    if (s.mmd_ready) mmd_.push_back(s.mmd);
    tntk_.push_back(s.tntk);
    kappa_min_ = std::min(kappa_min_, s.kappa);
    kappa_max_ = std::max(kappa_max_, s.kappa);
  }

  void Finish(const PreparedPhase& pp, const std::vector<bool>& selected,
              const std::vector<int>& classes, ResultRow& r) {
    const double nan = std::nan("");
    // Picks by footage: (segment, frame index), sorted; what their labels hold.
    std::vector<std::pair<const PreparedSegment*, std::int64_t>> picks;
    std::int64_t boxes = 0, empty = 0;
    for (std::size_t i = 0; i < pp.stream.size(); ++i)
      if (selected[i]) {
        picks.emplace_back(pp.stream[i].segment, static_cast<std::int64_t>(pp.stream[i].index));
        const std::int64_t n = LabelledBoxes(pp, i, classes);
        boxes += n;
        empty += n == 0;
      }
    const double count = static_cast<double>(picks.size());
    r.pick_boxes_mean = picks.empty() ? nan : static_cast<double>(boxes) / count;
    r.pick_empty_share = picks.empty() ? nan : static_cast<double>(empty) / count;
    std::sort(picks.begin(), picks.end());
    std::int64_t run = 0, longest = 0, near = 0;
    for (std::size_t k = 0; k < picks.size(); ++k) {
      const bool follows = k > 0 && picks[k - 1].first == picks[k].first &&
                           picks[k].second - picks[k - 1].second == 1;
      run = follows ? run + 1 : 1;
      longest = std::max(longest, run);
      const bool near_before = k > 0 && picks[k - 1].first == picks[k].first &&
                               picks[k].second - picks[k - 1].second <= 2;
      const bool near_after = k + 1 < picks.size() && picks[k + 1].first == picks[k].first &&
                              picks[k + 1].second - picks[k].second <= 2;
      near += near_before || near_after;
    }
    r.pick_run_max = longest;
    r.pick_near_share = picks.empty() ? nan : static_cast<double>(near) / picks.size();
    double distance = 0;
    std::size_t measured = 0;
    for (const FrameRef& v : pp.validation) {
      const auto at = static_cast<std::int64_t>(v.index);
      auto it = std::lower_bound(picks.begin(), picks.end(), std::make_pair(v.segment, at));
      std::int64_t best = -1;
      if (it != picks.end() && it->first == v.segment) best = it->second - at;
      if (it != picks.begin() && std::prev(it)->first == v.segment) {
        const std::int64_t d = at - std::prev(it)->second;
        best = best < 0 ? d : std::min(best, d);
      }
      if (best < 0) continue;  // no pick in this footage
      distance += static_cast<double>(best);
      ++measured;
    }
    r.heldout_pick_distance = measured ? distance / static_cast<double>(measured) : nan;
    if (mmd_.size() >= 2) {
      double mean = 0, sq = 0;
      for (double d : mmd_) mean += d;
      mean /= static_cast<double>(mmd_.size());
      for (double d : mmd_) sq += (d - mean) * (d - mean);
      const double sd = std::sqrt(sq / static_cast<double>(mmd_.size() - 1));
      r.mmd_cv = mean > 0 ? sd / mean : nan;
    } else {
      r.mmd_cv = nan;
    }
    r.kappa_min = tntk_.empty() ? nan : kappa_min_;
    r.kappa_max = tntk_.empty() ? nan : kappa_max_;
    if (tntk_.empty()) {
      r.tntk_median = nan;
    } else {
      auto mid = tntk_.begin() + static_cast<std::ptrdiff_t>(tntk_.size() / 2);
      std::nth_element(tntk_.begin(), mid, tntk_.end());
      r.tntk_median = *mid;
    }
  }

 private:
  std::vector<double> mmd_, tntk_;
  double kappa_min_ = std::numeric_limits<double>::infinity();
  double kappa_max_ = -std::numeric_limits<double>::infinity();
};

// One streamed frame's score, kept for the arm's picks file.
struct ScoredFrame {
  double value = 0, tntk = 0, dynamics = 0, mmd = 0, kappa = 0, misfit = 0;
  bool mmd_in_value = false, settled = true, degenerate = false;
};

// DIR/picks-pN.csv (docs/evaluation.md, "Diagnostics"): every streamed
// frame of the phase, where it is in its footage, its score, how many boxes
// of `classes` its labels hold and whether the arm picked it, so a
// selection can be read frame by frame.
Status WritePicks(const std::string& path, const PreparedPhase& pp,
                  const std::vector<ScoredFrame>& scored, const std::vector<bool>& selected,
                  const std::vector<int>& classes) {
  std::ostringstream csv;
  csv.precision(9);
  csv << "stream_index,footage,frame,value,tntk,dynamics,mmd,mmd_in_value,kappa,settled,"
         "degenerate,oracle_boxes,selected,misfit\n";
  for (std::size_t i = 0; i < pp.stream.size(); ++i) {
    const ScoredFrame& s = scored[i];
    std::string footage = pp.stream[i].segment->label;  // has commas: quoted, as RFC 4180 says
    for (std::size_t q = footage.find('"'); q != std::string::npos; q = footage.find('"', q + 2))
      footage.insert(q, 1, '"');
    const std::int64_t boxes = LabelledBoxes(pp, i, classes);
    csv << i << ",\"" << footage << "\"," << pp.stream[i].index << ',' << s.value << ',' << s.tntk
        << ',' << s.dynamics << ',' << s.mmd << ',' << (s.mmd_in_value ? 1 : 0) << ',' << s.kappa
        << ',' << (s.settled ? 1 : 0) << ',' << (s.degenerate ? 1 : 0) << ',' << boxes << ','
        << (selected[i] ? 1 : 0) << ',' << s.misfit << '\n';
  }
  const std::string text = csv.str();
  return WriteFileDurably(path, std::string_view(text));
}

}  // namespace

std::string ArmSpec::Slug() const {
  std::string s;
  for (char c : method.name) s += (c == ':' || c == '/' || c == '=') ? '-' : c;
  char tail[64];
  std::snprintf(tail, sizeof tail, "_r%g_s%lld", rate, static_cast<long long>(seed));
  return s + tail;
}

Result<ArmResult> RunArm(const scenario::Scenario& sc, const PreparedScenario& prepared,
                         const ArmSpec& arm, const std::string& arm_dir) {
  config::Config config = sc.config;
  FS_RETURN_IF_ERROR(arm.method.ApplyTo(config, arm.rate, arm.seed));
  std::error_code ec;
  std::filesystem::create_directories(arm_dir, ec);
  if (ec) return IoError("cannot create '" + arm_dir + "': " + ec.message());

  // valuation.kernel = "head-gradient": the kernel's feature is the arm's
  // current head's gradient on the frame's map (learning::DetectWithGradient, as the
  // daemon's valuation stage).
  const bool head_gradient = config.valuation.kernel == config::KernelFeature::kHeadGradient;
  const std::size_t kernel_dim =
      head_gradient ? learning::HeadGradientDim(prepared.initial_head) : prepared.dim;
  if (head_gradient && prepared.reference == "source_domain")
    return InvalidArgument("method '" + arm.method.name +
                           "': the head-gradient kernel has no source-domain profile (its "
                           "reference is the stream's own); use scenario.reference = \"stream\"");
  FS_ASSIGN_OR_RETURN(auto reference, MakeReference(config.valuation.mmd, prepared, kernel_dim));
  FS_ASSIGN_OR_RETURN(auto scorer, valuation::TemporalScorer::Create(
                                       config.valuation, kernel_dim, std::move(reference),
                                       config.selection.block_frames));

  // event and density read a detector on every frame: the vehicle's head,
  // or (variant oracle) the oracle's labels, which needs every frame up.
  // So does logdet with a detector weight (the daemon's head runs on every
  // learning.detect_every-th frame whatever the policy).
  const bool detects = arm.method.family == "event" || arm.method.family == "density" ||
                       config.selection.logdet_objects_weight > 0 ||
                       config.selection.logdet_changes_weight > 0;
  const bool on_oracle = detects && arm.method.variant == "oracle";
  const std::vector<int> classes(config.learning.classes.begin(), config.learning.classes.end());
  learning::DecodeOptions decode;
  decode.score_threshold = static_cast<float>(config.learning.score_threshold);
  learning::DetectionHead head = prepared.initial_head;
  head.Fold();
  config::LearningConfig learning = config.learning;
  learning.validation_share = 0;  // held out by the scenario, not from the selected frames

  std::vector<learning::Phase> labelled;  // every phase so far, as the store would have them
  std::unordered_map<std::int64_t, FrameRef> by_id;
  std::vector<valuation::FrameScore> scores;
  scores.reserve(scorer.max_final_per_call());
  std::vector<valuation::Decision> decisions;
  std::vector<double> feature(kernel_dim);
  learning::HeadScratch scratch;
  std::uint64_t seq = 0;
  ArmResult result;

  // The head on every held-out frame of every phase: AP@50 into `r`, the
  // boxes returned (the bootstrap resamples the last phase's).
  auto validate = [&](const learning::DetectionHead& h, int number, ResultRow& r) {
    std::vector<std::vector<learning::Box>> detections, truth;
    std::vector<int> phases;
    for (std::size_t q = 0; q < prepared.phases.size(); ++q) {
      const PreparedPhase& vp = prepared.phases[q];
      for (std::size_t k = 0; k < vp.validation.size(); ++k) {
        const FrameRef& f = vp.validation[k];
        detections.push_back(h.Detect(f.segment->Map(f.index), f.segment->width, f.segment->height,
                                      decode, scratch));
        truth.push_back(vp.truth[k]);
        phases.push_back(static_cast<int>(q + 1));
      }
    }
    const auto all = learning::ScoreDetections(detections, truth, phases, h.class_ids());
    std::vector<std::vector<learning::Box>> seen_d, seen_t;
    std::vector<int> seen_p;
    for (std::size_t k = 0; k < phases.size(); ++k)
      if (phases[k] <= number) {
        seen_d.push_back(detections[k]);
        seen_t.push_back(truth[k]);
        seen_p.push_back(phases[k]);
      }
    const auto seen = learning::ScoreDetections(seen_d, seen_t, seen_p, h.class_ids());
    for (int c : h.class_ids()) {
      auto it = all.ap50.find(c);
      r.ap50[ClassName(c)] = it == all.ap50.end() ? std::nan("") : it->second;
    }
    r.map50 = all.map50.value_or(std::nan(""));
    auto it = all.phase_map50.find(number);
    r.map50_phase = it == all.phase_map50.end() ? std::nan("") : it->second;
    r.map50_seen = number == 0 ? std::nan("") : seen.map50.value_or(std::nan(""));
    r.scenario = sc.name;
    r.method = arm.method.name;
    r.rate = arm.rate;
    r.seed = arm.seed;
    r.phase = number;
    return detections;
  };

  // Phase 0: the first head, before any retrain.
  {
    ResultRow r;
    validate(head, 0, r);
    r.phase_name = "initial";
    result.rows.push_back(std::move(r));
  }

  for (std::size_t p = 0; p < prepared.phases.size(); ++p) {
    const PreparedPhase& pp = prepared.phases[p];
    const int number = static_cast<int>(p + 1);
    config::SelectionConfig selection = config.selection;
    selection.seed = arm.seed * 1000 + number;
    auto selector = valuation::MakeSelector(selection, feature.size());
    if (!selector.ok()) return selector.status();
    decisions.reserve((*selector)->max_decisions_per_call());
    scorer.RestartBlock();  // a new selector: kappa's blocks are its blocks

    // 1. Stream: valuation, the head's view, selection.
    const std::uint64_t first_seq = seq + 1;
    std::vector<int> objects(pp.stream.size(), 0), changes(pp.stream.size(), 0);
    std::vector<bool> selected(pp.stream.size(), false);
    std::vector<ScoredFrame> scored(pp.stream.size());
    Diagnostics diagnostics;
    Digest stream_digest;
    learning::DetectionCadence cadence(config.learning.detect_every);
    auto decide = [&] {
      for (const auto& d : decisions)
        if (d.selected) selected[d.seq - first_seq] = true;
      decisions.clear();
    };
    // The diagnostic reverse=1 (scenario.h) ranks by the value negated; the
    // picks files keep the scorer's own value.
    const bool reverse = arm.method.family == "framescope" && arm.method.reversed;
    auto offer = [&] {
      for (const auto& s : scores) {
        const std::size_t i = s.seq - first_seq;
        const FrameRef& f = pp.stream[i];
        scored[i] = {s.value,  s.tntk,         s.dynamics, s.mmd,       s.kappa,
                     s.misfit, s.mmd_in_value, s.settled,  s.degenerate};
        diagnostics.Add(s);
        valuation::Candidate c{s.seq, reverse ? -s.value : s.value, s.stream_time,
                               f.segment->jpeg_bytes[f.index], !s.degenerate};
        c.settled = s.settled;
        c.objects = objects[i];
        c.object_changes = changes[i];
        c.feature = s.kernel_feature;
        (*selector)->Offer(c, decisions);
        decide();
      }
      scores.clear();
    };
    for (std::size_t i = 0; i < pp.stream.size(); ++i) {
      const FrameRef& f = pp.stream[i];
      const auto row = f.segment->Pooled(f.index);
      stream_digest.Add(row.data(), row.size() * sizeof(float));
      if (detects) {
        // The daemon's rule (learning/detection_cadence.h); the oracle
        // variant sees the oracle's labels of every frame.
        learning::FrameObjects seen = cadence.Skipped();
        if (on_oracle) {
          std::vector<learning::Box> boxes;
          for (const auto& b : pp.stream_labels[i].boxes)
            if (std::find(classes.begin(), classes.end(), b.class_id) != classes.end())
              boxes.push_back(b);
          seen = cadence.Detected(std::move(boxes), f.segment_id);
        } else if (!cadence.due()) {
          cadence.CountDown();
        } else {
          seen = cadence.Detected(head.Detect(f.segment->Map(f.index), f.segment->width,
                                              f.segment->height, decode, scratch),
                                  f.segment_id);
        }
        objects[i] = seen.objects;
        changes[i] = seen.changes;
      }
      if (head_gradient) {
        learning::DetectWithGradient(head, f.segment->Map(f.index), f.segment->width,
                                     f.segment->height, decode, scratch, feature);
      } else {
        std::copy(row.begin(), row.end(), feature.begin());
      }
      ++seq;
      const auto t = std::chrono::nanoseconds(static_cast<std::int64_t>(
          1e9 * static_cast<double>(seq) / std::max(1.0, f.segment->fps)));
      FS_RETURN_IF_ERROR(scorer.Push(seq, f.segment_id, t, feature, scores));
      offer();
    }
    scorer.EndSegment(scores);
    offer();
    (*selector)->Flush(decisions);
    decide();

    // 2. Labels, as the store keeps them. The value a frame is stored with
    // ranks it for replay: FrameScope's own, a baseline's frames at random
    // (each arm replays by its own method, not by FrameScope's value).
    std::mt19937_64 replay_key(static_cast<std::uint64_t>(arm.seed) * 104729 + number);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    const bool own_ranking = arm.method.family == "framescope" && arm.method.ranked_replay;
    learning::Phase phase{number, {}};
    Digest selected_digest;
    ResultRow r;
    for (std::size_t i = 0; i < pp.stream.size(); ++i) {
      const FrameLabels& l = pp.stream_labels[i];
      r.filter_cloud_bytes_up += l.bytes_up;
      if (!selected[i]) continue;
      store::LabeledFrame lf;
      lf.id = FrameId(number, i);
      lf.jpeg_path = pp.stream[i].segment->Jpeg(pp.stream[i].index);
      const double key = uniform(replay_key);  // drawn for every pick: same picks, same keys
      lf.value = !own_ranking ? key : reverse ? -scored[i].value : scored[i].value;
      for (const auto& b : l.boxes) lf.labels.push_back(b);
      by_id[lf.id] = pp.stream[i];
      phase.frames.push_back(std::move(lf));
      selected_digest.Add(&i, sizeof i);
      ++r.frames_selected;
      r.bytes_up += l.bytes_up;
      r.bytes_down += l.bytes_down;
    }
    labelled.push_back(std::move(phase));

    // 3. Retrain on the daemon's training set.
    std::mt19937_64 rng(static_cast<std::uint64_t>(arm.seed) * 7919 + number);
    const learning::TrainingSet set = learning::BuildTrainingSet(labelled, learning, rng);
    std::vector<TrainExample> examples;
    for (const auto& e : set.entries) {
      if (e.split != learning::Split::kTrain) continue;
      const FrameRef& f = by_id.at(e.frame_id);
      examples.push_back({f.segment->Map(f.index), f.segment->width, f.segment->height, e.boxes});
    }
    const auto t0 = std::chrono::steady_clock::now();
    head = TrainHead(std::move(head), examples, learning, learning.steps,
                     static_cast<std::uint64_t>(arm.seed) * 1000 + number);
    r.train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string head_path = arm_dir + "/head-p" + std::to_string(number) + ".json";
    FS_RETURN_IF_ERROR(head.Save(head_path));

    // 4. Validation on every held-out frame.
    std::vector<std::vector<learning::Box>> detections = validate(head, number, r);
    r.phase_name = pp.name;
    r.frames_streamed = static_cast<std::int64_t>(pp.stream.size());
    r.train_frames = set.new_frames + set.replay_frames;
    r.replay_frames = set.replay_frames;
    r.filter_cloud_bytes_down = r.bytes_down;
    // Ranking by the oracle's labels is filtering on the cloud: every frame went up.
    if (on_oracle) r.bytes_up = r.filter_cloud_bytes_up;
    r.train_cloud_bytes_up = r.filter_cloud_bytes_up;
    r.train_cloud_bytes_down = FileSize(head_path);
    diagnostics.Finish(pp, selected, classes, r);
    FS_RETURN_IF_ERROR(WritePicks(arm_dir + "/picks-p" + std::to_string(number) + ".csv", pp,
                                  scored, selected, classes));
    r.stream_digest = stream_digest.Hex();
    r.selected_digest = selected_digest.Hex();
    result.rows.push_back(std::move(r));
    if (p + 1 == prepared.phases.size()) result.final_detections = std::move(detections);
  }
  return result;
}

}  // namespace framescope::evaluation
