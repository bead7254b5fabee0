#include "framescope/learning/head.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "framescope/base/boxes.h"
#include "framescope/base/durable_file.h"
#include "json_file.h"

namespace framescope::learning {
namespace {

constexpr const char* kFormat = "framescope-head";
constexpr int kFormatVersion = 1;

nlohmann::json Array(const Eigen::VectorXf& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

// Reads a float array of exactly `n` finite numbers from field `name`.
Status ReadArray(const nlohmann::json& j, const std::string& where, const char* name, std::size_t n,
                 Eigen::VectorXf& out) {
  const auto it = j.find(name);
  if (it == j.end() || !it->is_array())
    return Corrupt(where + ": '" + name + "' is missing or not an array");
  if (it->size() != n)
    return Corrupt(where + ": '" + name + "' has " + std::to_string(it->size()) +
                   " numbers, expected " + std::to_string(n));
  out.resize(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = (*it)[i];
    if (!x.is_number() || !std::isfinite(x.get<double>()))
      return Corrupt(where + ": '" + name + "'[" + std::to_string(i) + "] is not a finite number");
    out[static_cast<Eigen::Index>(i)] = x.get<float>();
  }
  return Status::Ok();
}

float Sigmoid(float z) {
  return 1.0f / (1.0f + std::exp(-z));
}

}  // namespace

DetectionHead DetectionHead::FreshFromMaps(std::vector<int> classes,
                                           std::span<const FeatureMapView> maps,
                                           BackboneInfo backbone) {
  const int channels = maps.empty() ? 0 : maps.front().channels;
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(channels), sq = Eigen::VectorXd::Zero(channels);
  double cells = 0;
  for (const auto& m : maps) {
    const Eigen::Map<const Eigen::MatrixXf> f(m.data, static_cast<Eigen::Index>(m.cells()),
                                              channels);
    sum += f.cast<double>().colwise().sum().transpose();
    sq += f.cast<double>().array().square().colwise().sum().matrix().transpose();
    cells += static_cast<double>(m.cells());
  }
  const Eigen::VectorXd mean = sum / std::max(1.0, cells);
  const Eigen::VectorXd var =
      (sq / std::max(1.0, cells) - mean.array().square().matrix()).cwiseMax(0.0);
  return Fresh(std::move(classes), mean.cast<float>(), var.cwiseSqrt().cast<float>(),
               std::move(backbone));
}

DetectionHead DetectionHead::Fresh(std::vector<int> classes, const Eigen::VectorXf& mean,
                                   const Eigen::VectorXf& stddev, BackboneInfo backbone) {
  DetectionHead h;
  h.classes_ = std::move(classes);
  h.backbone_ = std::move(backbone);
  h.mean_ = mean;
  h.inv_std_ = stddev.cwiseMax(1e-3f).cwiseInverse();
  h.weights_ = Eigen::MatrixXf::Zero(h.outputs(), mean.size());
  h.bias_ = Eigen::VectorXf::Zero(h.outputs());
  h.bias_.head(h.classes()).setConstant(kPriorLogit);
  h.Fold();
  return h;
}

Result<DetectionHead> DetectionHead::Load(const std::string& path) {
  auto read = ReadJsonObject(path, "head file");
  if (!read.ok()) return read.status();
  const nlohmann::json& j = *read;
  if (j.value("format", "") != kFormat)
    return Corrupt(path + ": 'format' is not \"" + std::string(kFormat) + "\"");
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() != kFormatVersion)
    return Corrupt(path + ": 'version' must be " + std::to_string(kFormatVersion));
  DetectionHead h;
  if (!j.contains("classes") || !j["classes"].is_array() || j["classes"].empty())
    return Corrupt(path + ": 'classes' must be a non-empty array of class ids");
  for (const auto& c : j["classes"]) {
    if (!c.is_number_integer() || c.get<int>() < 0)
      return Corrupt(path + ": 'classes' holds something other than a class id");
    h.classes_.push_back(c.get<int>());
  }
  if (!j.contains("channels") || !j["channels"].is_number_integer() ||
      j["channels"].get<int>() <= 0 || j["channels"].get<int>() > 1 << 16)
    return Corrupt(path + ": 'channels' must be a positive integer");
  const auto channels = static_cast<std::size_t>(j["channels"].get<int>());
  const auto outputs = static_cast<std::size_t>(h.outputs());
  if (!j.contains("backbone") || !j["backbone"].is_object())
    return Corrupt(path + ": 'backbone' is missing");
  const auto& bb = j["backbone"];
  h.backbone_.model = bb.value("model", "");
  h.backbone_.output = bb.value("output", "");
  h.backbone_.input_width = bb.value("input_width", 0);
  h.backbone_.input_height = bb.value("input_height", 0);
  if (h.backbone_.model.empty() || h.backbone_.output.empty() || h.backbone_.input_width <= 0 ||
      h.backbone_.input_height <= 0)
    return Corrupt(path + ": 'backbone' needs model, output, input_width and input_height");
  FS_RETURN_IF_ERROR(ReadArray(j, path, "mean", channels, h.mean_));
  FS_RETURN_IF_ERROR(ReadArray(j, path, "inv_std", channels, h.inv_std_));
  FS_RETURN_IF_ERROR(ReadArray(j, path, "bias", outputs, h.bias_));
  Eigen::VectorXf flat;
  FS_RETURN_IF_ERROR(ReadArray(j, path, "weights", outputs * channels, flat));
  h.weights_ =
      Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          flat.data(), static_cast<Eigen::Index>(outputs), static_cast<Eigen::Index>(channels));
  h.Fold();
  return h;
}

Status DetectionHead::Save(const std::string& path) const {
  nlohmann::json j;
  j["format"] = kFormat;
  j["version"] = kFormatVersion;
  j["classes"] = classes_;
  j["channels"] = channels();
  j["backbone"] = {{"model", backbone_.model},
                   {"output", backbone_.output},
                   {"input_width", backbone_.input_width},
                   {"input_height", backbone_.input_height}};
  j["mean"] = Array(mean_);
  j["inv_std"] = Array(inv_std_);
  j["bias"] = Array(bias_);
  // Row-major: output o's weights are weights[o * channels .. + channels).
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = weights_;
  j["weights"] = Array(Eigen::Map<const Eigen::VectorXf>(rm.data(), rm.size()));
  const std::string text = j.dump() + "\n";
  return WriteFileDurably(path, text);
}

void DetectionHead::Fold() {
  // W ((f - m) .* s) + b = (W diag(s)) f + (b - W diag(s) m).
  folded_weights_ = weights_ * inv_std_.asDiagonal();
  folded_bias_ = bias_ - folded_weights_ * mean_;
}

void DetectionHead::Forward(const FeatureMapView& map, Eigen::MatrixXf& logits) const {
  // The map is channels x cells, row-major: as a column-major matrix it is
  // cells x channels.
  const Eigen::Map<const Eigen::MatrixXf> f(map.data, static_cast<Eigen::Index>(map.cells()),
                                            map.channels);
  logits.resize(outputs(), static_cast<Eigen::Index>(map.cells()));
  logits.noalias() = folded_weights_ * f.transpose();
  logits.colwise() += folded_bias_;
}

std::vector<Box> DetectionHead::Decode(const Eigen::MatrixXf& logits, int grid_width,
                                       int grid_height, int frame_width, int frame_height,
                                       const DecodeOptions& options) const {
  std::vector<Box> boxes;
  const float sx = static_cast<float>(frame_width) / static_cast<float>(grid_width);
  const float sy = static_cast<float>(frame_height) / static_cast<float>(grid_height);
  const int k_count = classes();
  for (int k = 0; k < k_count; ++k) {
    for (int y = 0; y < grid_height; ++y) {
      for (int x = 0; x < grid_width; ++x) {
        const int cell = y * grid_width + x;
        const float z = logits(k, cell);
        // A peak is at least every neighbour (the sigmoid is monotone, so
        // logits compare as probabilities do).
        bool peak = true;
        for (int dy = -1; dy <= 1 && peak; ++dy)
          for (int dx = -1; dx <= 1 && peak; ++dx) {
            const int nx = x + dx, ny = y + dy;
            if ((dx || dy) && nx >= 0 && ny >= 0 && nx < grid_width && ny < grid_height &&
                logits(k, ny * grid_width + nx) > z)
              peak = false;
          }
        if (!peak) continue;
        const float p = Sigmoid(z);
        if (p < options.score_threshold) continue;
        const float base = static_cast<float>(k_count);
        const auto row = [&](int r) { return logits(static_cast<Eigen::Index>(base) + r, cell); };
        // Sizes are clamped to the frame so a wild logit cannot overflow.
        const float w =
            std::min(std::exp(std::min(row(0), 8.0f)), static_cast<float>(grid_width)) * sx;
        const float h =
            std::min(std::exp(std::min(row(1), 8.0f)), static_cast<float>(grid_height)) * sy;
        const float cx = (static_cast<float>(x) + std::clamp(row(2), 0.0f, 1.0f)) * sx;
        const float cy = (static_cast<float>(y) + std::clamp(row(3), 0.0f, 1.0f)) * sy;
        Box b;
        b.class_id = classes_[static_cast<std::size_t>(k)];
        b.score = p;
        b.x1 = std::max(0.0f, cx - w / 2);
        b.y1 = std::max(0.0f, cy - h / 2);
        b.x2 = std::min(static_cast<float>(frame_width), cx + w / 2);
        b.y2 = std::min(static_cast<float>(frame_height), cy + h / 2);
        boxes.push_back(b);
      }
    }
  }
  return Nms(std::move(boxes), options.nms_iou, options.max_detections);
}

std::vector<Box> DetectionHead::Detect(const FeatureMapView& map, int frame_width, int frame_height,
                                       const DecodeOptions& options,
                                       Eigen::MatrixXf& scratch) const {
  if (map.empty() || map.channels != channels()) return {};
  Forward(map, scratch);
  return Decode(scratch, map.width, map.height, frame_width, frame_height, options);
}

std::vector<Box> Nms(std::vector<Box> boxes, float iou, int max_boxes) {
  std::stable_sort(boxes.begin(), boxes.end(),
                   [](const Box& a, const Box& b) { return a.score > b.score; });
  ClassWiseNms(boxes, iou, static_cast<std::size_t>(std::max(0, max_boxes)));
  return boxes;
}

}  // namespace framescope::learning
