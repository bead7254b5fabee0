#include "framescope/learning/validation.h"

#include <opencv2/imgcodecs.hpp>
#include <set>

#include "framescope/learning/average_precision.h"

namespace framescope::learning {
namespace {

std::optional<double> MeanAp(std::span<const std::vector<Box>> detections,
                             std::span<const std::vector<Box>> truth,
                             const std::vector<int>& classes, std::map<int, double>* per_class) {
  double sum = 0;
  int n = 0;
  for (int c : classes) {
    const auto r = AveragePrecision(detections, truth, c, 0.5f);
    if (!r.defined) continue;
    if (per_class) (*per_class)[c] = r.ap;
    sum += r.ap;
    ++n;
  }
  if (n == 0) return std::nullopt;
  return sum / n;
}

}  // namespace

HeadScores ScoreDetections(std::span<const std::vector<Box>> detections,
                           std::span<const std::vector<Box>> truth, std::span<const int> phases,
                           const std::vector<int>& classes) {
  HeadScores s;
  s.map50 = MeanAp(detections, truth, classes, &s.ap50);
  for (int p : std::set<int>(phases.begin(), phases.end())) {
    std::vector<std::vector<Box>> d, t;
    for (std::size_t i = 0; i < phases.size(); ++i)
      if (phases[i] == p) {
        d.push_back(detections[i]);
        t.push_back(truth[i]);
      }
    if (auto m = MeanAp(d, t, classes, nullptr)) s.phase_map50[p] = *m;
  }
  return s;
}

nlohmann::json HeadScores::ToJson() const {
  nlohmann::json j;
  j["map50"] = map50 ? nlohmann::json(*map50) : nlohmann::json(nullptr);
  j["ap50"] = nlohmann::json::object();
  for (const auto& [c, ap] : ap50) j["ap50"][std::to_string(c)] = ap;
  j["phase_map50"] = nlohmann::json::object();
  for (const auto& [p, m] : phase_map50) j["phase_map50"][std::to_string(p)] = m;
  return j;
}

Result<ValidationReport> Validate(const std::vector<ManifestEntry>& frames,
                                  const DetectionHead& candidate, const DetectionHead* active,
                                  valuation::Backbone& backbone, float score_threshold,
                                  const std::function<bool()>& keep_going) {
  DecodeOptions decode;
  decode.score_threshold = score_threshold;
  std::vector<std::vector<Box>> truth, by_candidate, by_active;
  std::vector<int> phases;
  std::vector<float> pooled(backbone.dim());
  HeadScratch scratch;
  // Each head reads its own map output (a candidate of a new kind may read
  // another one than the active head): one pass per distinct output.
  const auto detect = [&](const DetectionHead& head,
                          const cv::Mat& bgr) -> Result<std::vector<Box>> {
    FS_RETURN_IF_ERROR(backbone.SetMapOutput(head.backbone().output));
    FS_RETURN_IF_ERROR(backbone.Extract(bgr, pooled));
    const cv::Mat& m = backbone.feature_map();
    if (m.dims != 4) return InvalidArgument("validation: the backbone gives no feature map");
    const FeatureMapView view{m.ptr<float>(), m.size[1], m.size[2], m.size[3]};
    return head.Detect(view, bgr.cols, bgr.rows, decode, scratch);
  };
  const bool same_map = !active || active->backbone().output == candidate.backbone().output;
  for (const auto& e : frames) {
    if (e.split != Split::kValidation) continue;
    if (keep_going && !keep_going()) return Unavailable("validation stopped");
    const cv::Mat bgr = cv::imread(e.image, cv::IMREAD_COLOR);
    if (bgr.empty())
      return NotFound("validation: cannot read '" + e.image + "' (frame " +
                      std::to_string(e.frame_id) + ")");
    FS_ASSIGN_OR_RETURN(auto c, detect(candidate, bgr));
    by_candidate.push_back(std::move(c));
    if (active && same_map) {
      // The map of the pass just made.
      const cv::Mat& m = backbone.feature_map();
      const FeatureMapView view{m.ptr<float>(), m.size[1], m.size[2], m.size[3]};
      by_active.push_back(active->Detect(view, bgr.cols, bgr.rows, decode, scratch));
    } else if (active) {
      FS_ASSIGN_OR_RETURN(auto a, detect(*active, bgr));
      by_active.push_back(std::move(a));
    }
    truth.push_back(e.boxes);
    phases.push_back(e.phase);
  }
  ValidationReport r;
  r.frames = static_cast<int>(truth.size());
  r.candidate = ScoreDetections(by_candidate, truth, phases, candidate.class_ids());
  if (active) r.active = ScoreDetections(by_active, truth, phases, candidate.class_ids());
  return r;
}

}  // namespace framescope::learning
