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
// Version 1: a plain head with log-size-offset boxes. Version 2 adds
// `features`, `box_encoding`, `box_unit_px` and the optional `lift`.
constexpr int kPlainVersion = 1;
constexpr int kLatestVersion = 2;
constexpr int kLiftTaps = DetectionHead::kLiftKernel * DetectionHead::kLiftKernel;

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

const char* BoxEncodingName(BoxEncoding e) {
  switch (e) {
    case BoxEncoding::kLogSizeOffset:
      return "log-size-offset";
    case BoxEncoding::kEdgeDistances:
      return "edge-distances";
  }
  return "?";
}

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
  h.map_channels_ = static_cast<int>(mean.size());
  h.inv_std_ = stddev.cwiseMax(1e-3f).cwiseInverse();
  h.weights_ = Eigen::MatrixXf::Zero(h.outputs(), mean.size());
  h.bias_ = Eigen::VectorXf::Zero(h.outputs());
  h.bias_.head(h.classes()).setConstant(kPriorLogit);
  h.Fold();
  return h;
}

Result<DetectionHead> DetectionHead::Load(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto read, ReadJsonObject(path, "head file"));
  const nlohmann::json& j = read;
  if (j.value("format", "") != kFormat)
    return Corrupt(path + ": 'format' is not \"" + std::string(kFormat) + "\"");
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() < kPlainVersion || j["version"].get<int>() > kLatestVersion)
    return Corrupt(path + ": 'version' must be " + std::to_string(kPlainVersion) + " or " +
                   std::to_string(kLatestVersion));
  const int version = j["version"].get<int>();
  DetectionHead h;
  if (!j.contains("classes") || !j["classes"].is_array() || j["classes"].empty())
    return Corrupt(path + ": 'classes' must be a non-empty array of class ids");
  for (const auto& c : j["classes"]) {
    if (!c.is_number_integer() || c.get<int>() < 0)
      return Corrupt(path + ": 'classes' holds something other than a class id");
    h.classes_.push_back(c.get<int>());
  }
  const auto positive = [&](const char* name, int& out) -> Status {
    if (!j.contains(name) || !j[name].is_number_integer() || j[name].get<int>() <= 0 ||
        j[name].get<int>() > 1 << 16)
      return Corrupt(path + ": '" + name + "' must be a positive integer");
    out = j[name].get<int>();
    return Status::Ok();
  };
  FS_RETURN_IF_ERROR(positive("channels", h.map_channels_));
  int features = h.map_channels_;
  if (version >= 2) {
    FS_RETURN_IF_ERROR(positive("features", features));
    const std::string encoding = j.value("box_encoding", "");
    if (encoding == BoxEncodingName(BoxEncoding::kLogSizeOffset))
      h.box_encoding_ = BoxEncoding::kLogSizeOffset;
    else if (encoding == BoxEncodingName(BoxEncoding::kEdgeDistances))
      h.box_encoding_ = BoxEncoding::kEdgeDistances;
    else
      return Corrupt(path + ": 'box_encoding' must be \"log-size-offset\" or \"edge-distances\"");
    if (!j.contains("box_unit_px") || !j["box_unit_px"].is_number() ||
        !(j["box_unit_px"].get<double>() > 0) || !std::isfinite(j["box_unit_px"].get<double>()))
      return Corrupt(path + ": 'box_unit_px' must be a positive number");
    h.box_unit_px_ = j["box_unit_px"].get<float>();
    if (j.contains("lift")) {
      const auto& lift = j["lift"];
      if (!lift.is_object() || !lift.contains("source") || !lift["source"].is_array() ||
          lift["source"].size() != static_cast<std::size_t>(features))
        return Corrupt(path + ": 'lift.source' must hold one map channel per feature (" +
                       std::to_string(features) + ")");
      for (const auto& c : lift["source"]) {
        if (!c.is_number_integer() || c.get<int>() < 0 || c.get<int>() >= h.map_channels_)
          return Corrupt(path + ": 'lift.source' holds something other than a map channel");
        h.lift_source_.push_back(c.get<int>());
      }
      Eigen::VectorXf taps;
      FS_RETURN_IF_ERROR(ReadArray(lift, path + ": 'lift'", "weights",
                                   static_cast<std::size_t>(features) * kLiftTaps, taps));
      h.lift_weights_ =
          Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
              taps.data(), features, kLiftTaps);
    } else if (features != h.map_channels_) {
      return Corrupt(path + ": 'features' differs from 'channels' but there is no 'lift'");
    }
  }
  const auto n_features = static_cast<std::size_t>(features);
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
  FS_RETURN_IF_ERROR(ReadArray(j, path, "mean", n_features, h.mean_));
  FS_RETURN_IF_ERROR(ReadArray(j, path, "inv_std", n_features, h.inv_std_));
  FS_RETURN_IF_ERROR(ReadArray(j, path, "bias", outputs, h.bias_));
  Eigen::VectorXf flat;
  FS_RETURN_IF_ERROR(ReadArray(j, path, "weights", outputs * n_features, flat));
  h.weights_ =
      Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          flat.data(), static_cast<Eigen::Index>(outputs), static_cast<Eigen::Index>(n_features));
  h.Fold();
  return h;
}

Status DetectionHead::Save(const std::string& path) const {
  const bool plain = !lifted() && box_encoding_ == BoxEncoding::kLogSizeOffset;
  nlohmann::json j;
  j["format"] = kFormat;
  j["version"] = plain ? kPlainVersion : kLatestVersion;
  j["classes"] = classes_;
  j["channels"] = channels();
  if (!plain) {
    j["features"] = features();
    j["box_encoding"] = BoxEncodingName(box_encoding_);
    j["box_unit_px"] = box_unit_px_;
    if (lifted()) {
      Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> taps = lift_weights_;
      j["lift"] = {{"source", lift_source_},
                   {"weights", Array(Eigen::Map<const Eigen::VectorXf>(taps.data(), taps.size()))}};
    }
  }
  j["backbone"] = {{"model", backbone_.model},
                   {"output", backbone_.output},
                   {"input_width", backbone_.input_width},
                   {"input_height", backbone_.input_height}};
  j["mean"] = Array(mean_);
  j["inv_std"] = Array(inv_std_);
  j["bias"] = Array(bias_);
  // Row-major: output o's weights are weights[o * features .. + features).
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = weights_;
  j["weights"] = Array(Eigen::Map<const Eigen::VectorXf>(rm.data(), rm.size()));
  const std::string text = j.dump() + "\n";
  return WriteFileDurably(path, text);
}

Result<DetectionHead> DetectionHead::WithClasses(const std::vector<int>& classes) const {
  if (classes.empty()) return InvalidArgument("a head needs at least one class");
  DetectionHead h = *this;
  h.classes_ = classes;
  const auto k_new = static_cast<Eigen::Index>(classes.size());
  h.weights_.resize(k_new + kRegressions, weights_.cols());
  h.bias_.resize(k_new + kRegressions);
  for (Eigen::Index k = 0; k < k_new; ++k) {
    const auto it =
        std::find(classes_.begin(), classes_.end(), classes[static_cast<std::size_t>(k)]);
    if (it == classes_.end())
      return NotFound("the head has no class " +
                      std::to_string(classes[static_cast<std::size_t>(k)]));
    const auto from = static_cast<Eigen::Index>(it - classes_.begin());
    h.weights_.row(k) = weights_.row(from);
    h.bias_[k] = bias_[from];
  }
  h.weights_.bottomRows(kRegressions) = weights_.bottomRows(kRegressions);
  h.bias_.tail(kRegressions) = bias_.tail(kRegressions);
  h.Fold();
  return h;
}

void DetectionHead::Fold() {
  // W ((f - m) .* s) + b = (W diag(s)) f + (b - W diag(s) m).
  folded_weights_ = weights_ * inv_std_.asDiagonal();
  folded_bias_ = bias_ - folded_weights_ * mean_;
}

void DetectionHead::Lift(const FeatureMapView& map, Eigen::MatrixXf& lifted) const {
  const int w = map.width, h = map.height;
  const auto cells = static_cast<Eigen::Index>(map.cells());
  lifted.setZero(cells, features());
  // Tap (dy, dx) adds weight * plane[y + dy][x + dx] over the cells where
  // that neighbour exists (zero padding, TF's SAME for a 3x3 stride 1).
  for (int f = 0; f < features(); ++f) {
    const float* plane =
        map.data +
        static_cast<std::size_t>(lift_source_[static_cast<std::size_t>(f)]) * map.cells();
    float* out = lifted.col(f).data();
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const float wt = lift_weights_(f, (dy + 1) * kLiftKernel + (dx + 1));
        const int y0 = std::max(0, -dy), y1 = std::min(h, h - dy);
        const int x0 = std::max(0, -dx), x1 = std::min(w, w - dx);
        for (int y = y0; y < y1; ++y) {
          const float* src = plane + (y + dy) * w + dx;
          float* dst = out + y * w;
          for (int x = x0; x < x1; ++x) dst[x] += wt * src[x];
        }
      }
    }
  }
}

Eigen::Map<const Eigen::MatrixXf> DetectionHead::Features(const FeatureMapView& map,
                                                          HeadScratch& scratch) const {
  const auto cells = static_cast<Eigen::Index>(map.cells());
  if (!lifted()) return Eigen::Map<const Eigen::MatrixXf>(map.data, cells, map.channels);
  Lift(map, scratch.lifted);
  return Eigen::Map<const Eigen::MatrixXf>(scratch.lifted.data(), cells, features());
}

void DetectionHead::Forward(const FeatureMapView& map, HeadScratch& scratch) const {
  // The map is channels x cells, row-major: as a column-major matrix it is
  // cells x channels; so are the lifted features.
  const auto f = Features(map, scratch);
  scratch.logits.resize(outputs(), f.rows());
  scratch.logits.noalias() = folded_weights_ * f.transpose();
  scratch.logits.colwise() += folded_bias_;
}

void DetectionHead::FeaturesAt(const FeatureMapView& map, std::span<const int> cells,
                               Eigen::MatrixXf& out) const {
  const int w = map.width, h = map.height;
  const auto n = static_cast<Eigen::Index>(cells.size());
  out.resize(n, features());
  if (!lifted()) {
    for (int c = 0; c < channels(); ++c) {
      const float* plane = map.data + static_cast<std::size_t>(c) * map.cells();
      for (Eigen::Index j = 0; j < n; ++j) out(j, c) = plane[cells[static_cast<std::size_t>(j)]];
    }
    return;
  }
  for (int f = 0; f < features(); ++f) {
    const float* plane =
        map.data +
        static_cast<std::size_t>(lift_source_[static_cast<std::size_t>(f)]) * map.cells();
    float taps[kLiftTaps];
    for (int i = 0; i < kLiftTaps; ++i) taps[i] = lift_weights_(f, i);
    for (Eigen::Index j = 0; j < n; ++j) {
      const int cell = cells[static_cast<std::size_t>(j)];
      const int y = cell / w, x = cell % w;
      // The taps in Lift's order, from zero, so a cell's feature is the
      // same float Lift computes. Most cells are inside the grid and need
      // no bounds checks (the loop's whole cost is these taps).
      float sum = 0;
      if (y > 0 && y < h - 1 && x > 0 && x < w - 1) {
        const float* p = plane + cell;
        sum += taps[0] * p[-w - 1];
        sum += taps[1] * p[-w];
        sum += taps[2] * p[-w + 1];
        sum += taps[3] * p[-1];
        sum += taps[4] * p[0];
        sum += taps[5] * p[1];
        sum += taps[6] * p[w - 1];
        sum += taps[7] * p[w];
        sum += taps[8] * p[w + 1];
      } else {
        for (int dy = -1; dy <= 1; ++dy) {
          if (y + dy < 0 || y + dy >= h) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            if (x + dx < 0 || x + dx >= w) continue;
            sum += taps[(dy + 1) * kLiftKernel + (dx + 1)] * plane[(y + dy) * w + x + dx];
          }
        }
      }
      out(j, f) = sum;
    }
  }
}

void DetectionHead::ForwardAt(const FeatureMapView& map, std::span<const int> cells,
                              HeadScratch& scratch) const {
  FeaturesAt(map, cells, scratch.gathered);
  scratch.logits.resize(outputs(), scratch.gathered.rows());
  scratch.logits.noalias() = folded_weights_ * scratch.gathered.transpose();
  scratch.logits.colwise() += folded_bias_;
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
        const auto row = [&](int r) { return logits(k_count + r, cell); };
        Box b;
        b.class_id = classes_[static_cast<std::size_t>(k)];
        b.score = p;
        if (box_encoding_ == BoxEncoding::kLogSizeOffset) {
          // Sizes are clamped to the frame so a wild logit cannot overflow.
          const float w =
              std::min(std::exp(std::min(row(0), 8.0f)), static_cast<float>(grid_width)) * sx;
          const float h =
              std::min(std::exp(std::min(row(1), 8.0f)), static_cast<float>(grid_height)) * sy;
          const float cx = (static_cast<float>(x) + std::clamp(row(2), 0.0f, 1.0f)) * sx;
          const float cy = (static_cast<float>(y) + std::clamp(row(3), 0.0f, 1.0f)) * sy;
          b.x1 = cx - w / 2;
          b.y1 = cy - h / 2;
          b.x2 = cx + w / 2;
          b.y2 = cy + h / 2;
        } else {
          // Input pixels to frame pixels: a cell is (input / grid) input
          // pixels and (frame / grid) frame pixels.
          const float ux = box_unit_px_ * static_cast<float>(grid_width) /
                           static_cast<float>(std::max(1, backbone_.input_width)) * sx;
          const float uy = box_unit_px_ * static_cast<float>(grid_height) /
                           static_cast<float>(std::max(1, backbone_.input_height)) * sy;
          const float ax = static_cast<float>(x) * sx, ay = static_cast<float>(y) * sy;
          b.x1 = ax - row(0) * ux;
          b.y1 = ay - row(1) * uy;
          b.x2 = ax + row(2) * ux;
          b.y2 = ay + row(3) * uy;
        }
        b.x1 = std::clamp(b.x1, 0.0f, static_cast<float>(frame_width));
        b.y1 = std::clamp(b.y1, 0.0f, static_cast<float>(frame_height));
        b.x2 = std::clamp(b.x2, 0.0f, static_cast<float>(frame_width));
        b.y2 = std::clamp(b.y2, 0.0f, static_cast<float>(frame_height));
        if (!(b.x2 > b.x1) || !(b.y2 > b.y1)) continue;  // inside out, or NaN
        boxes.push_back(b);
      }
    }
  }
  return Nms(std::move(boxes), options.nms_iou, options.max_detections);
}

std::vector<Box> DetectionHead::Detect(const FeatureMapView& map, int frame_width, int frame_height,
                                       const DecodeOptions& options, HeadScratch& scratch) const {
  if (map.empty() || map.channels != channels()) return {};
  Forward(map, scratch);
  return Decode(scratch.logits, map.width, map.height, frame_width, frame_height, options);
}

std::vector<Box> Nms(std::vector<Box> boxes, float iou, int max_boxes) {
  std::stable_sort(boxes.begin(), boxes.end(),
                   [](const Box& a, const Box& b) { return a.score > b.score; });
  ClassWiseNms(boxes, iou, static_cast<std::size_t>(std::max(0, max_boxes)));
  return boxes;
}

}  // namespace framescope::learning
