#include "framescope/valuation/backbone.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>

namespace framescope::valuation {
namespace {

std::string FirstLine(const char* what) {
  std::string s = what;
  // OpenCV messages span lines ("OpenCV(4.6.0) file:line: error: (-215) ...").
  auto nl = s.find('\n', 1);
  if (nl != std::string::npos) s = s.substr(0, nl);
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  while (!s.empty() && s.front() == '\n') s.erase(0, 1);
  return s;
}

// Global average pooling over everything but the channel axis of NCHW (or
// the identity for an [N, C] or [N, C, 1, 1] output).
void Pool(const cv::Mat& out, std::span<float> dst) {
  const float* p = out.ptr<float>();
  const std::size_t total = out.total();
  const std::size_t channels = dst.size();
  const std::size_t spatial = total / channels;
  for (std::size_t c = 0; c < channels; ++c) {
    double sum = 0;
    for (std::size_t k = 0; k < spatial; ++k) sum += static_cast<double>(p[c * spatial + k]);
    dst[c] = static_cast<float>(sum / static_cast<double>(spatial));
  }
}

// The layer to ask OpenCV for to get output `name`. OpenCV 4.6 imports an
// ONNX graph output as an alias layer placed after every other layer, and
// a forward pass runs every layer up to the last one asked for: asking for
// the alias of an early output (the stride-16 map of a model that also
// gives the head's stride-4 map) would run the whole network. The Identity
// node our converter ends each output with is a layer in its place,
// "onnx_node!NAME", and gives the same blob.
cv::String LayerFor(cv::dnn::Net& net, const std::string& name) {
  const std::string node = "onnx_node!" + name;
  return net.getLayerId(node) >= 0 ? node : name;
}

std::size_t Channels(const cv::Mat& out) {
  if (out.dims >= 2) return static_cast<std::size_t>(out.size[1]);
  return out.total();
}

}  // namespace

std::string ResolveModelPath(const std::string& model, const std::string& models_dir) {
  if (model.empty() || model[0] == '/' || models_dir.empty()) return model;
  return models_dir + "/" + model;
}

constexpr char kThumbnail[] = "builtin:thumbnail";
const cv::Size kThumbnailSize(16, 15);

Result<Backbone> Backbone::Load(const config::BackboneConfig& config,
                                const std::string& models_dir) {
  Backbone b;
  b.config_ = config;
  if (config.model == kThumbnail) {
    b.thumbnail_ = true;
    b.path_ = kThumbnail;
    b.dim_ = static_cast<std::size_t>(kThumbnailSize.area() * 3);
    return b;
  }
  b.path_ = ResolveModelPath(config.model, models_dir);
  const std::string key = "valuation.backbone.model = \"" + config.model + "\"";
  struct stat st;
  if (::stat(b.path_.c_str(), &st) != 0)
    return ErrnoStatus(key + ": cannot open '" + b.path_ + "'", errno);
  try {
    b.net_ = cv::dnn::readNetFromONNX(b.path_);
  } catch (const cv::Exception& e) {
    return Corrupt(key + ": '" + b.path_ + "' is not an ONNX model OpenCV can load (" +
                   FirstLine(e.what()) + ")");
  }
  if (b.net_.empty()) return Corrupt(key + ": '" + b.path_ + "' holds no network");
  b.net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  b.net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  b.output_names_ = {LayerFor(b.net_, config.output)};
  // The graph's declared outputs are not layers to OpenCV; ask for the name
  // and let a forward pass on a grey frame tell whether it exists and how
  // wide it is.
  cv::Mat grey(static_cast<int>(config.input_height), static_cast<int>(config.input_width), CV_8UC3,
               cv::Scalar(128, 128, 128));
  try {
    cv::dnn::blobFromImage(
        grey, b.blob_, config.scale,
        cv::Size(static_cast<int>(config.input_width), static_cast<int>(config.input_height)),
        cv::Scalar(config.mean[0], config.mean[1], config.mean[2]), config.swap_rb, false);
    b.net_.setInput(b.blob_);
    b.net_.forward(b.outputs_, b.output_names_);
  } catch (const cv::Exception& e) {
    return InvalidArgument("valuation.backbone.output = \"" + config.output + "\": model '" +
                           b.path_ + "' cannot produce it (" + FirstLine(e.what()) + ")");
  }
  if (b.outputs_.empty() || b.outputs_[0].empty() || b.outputs_[0].depth() != CV_32F)
    return InvalidArgument("valuation.backbone.output = \"" + config.output +
                           "\": no float output");
  b.dim_ = Channels(b.outputs_[0]);
  if (b.dim_ == 0) return InvalidArgument("valuation.backbone.output: empty output");
  return b;
}

Status Backbone::Extract(const cv::Mat& bgr, std::span<float> out, bool with_map) {
  if (out.size() != dim_) return InvalidArgument("backbone: output span has the wrong width");
  if (bgr.empty() || bgr.type() != CV_8UC3)
    return Corrupt("backbone: frame is not 8-bit, 3 channels");
  if (thumbnail_) {
    // Box averages over a 16 x 15 grid, by hand: cv::resize would allocate
    // a task object per call, and this path is meant to allocate nothing.
    const int gw = kThumbnailSize.width, gh = kThumbnailSize.height;
    for (int gy = 0; gy < gh; ++gy) {
      const int y0 = gy * bgr.rows / gh, y1 = std::max(y0 + 1, (gy + 1) * bgr.rows / gh);
      for (int gx = 0; gx < gw; ++gx) {
        const int x0 = gx * bgr.cols / gw, x1 = std::max(x0 + 1, (gx + 1) * bgr.cols / gw);
        std::uint32_t sum[3] = {0, 0, 0};
        for (int y = y0; y < y1; ++y) {
          const std::uint8_t* row = bgr.ptr<std::uint8_t>(y);
          for (int x = x0; x < x1; ++x)
            for (int c = 0; c < 3; ++c) sum[c] += row[3 * x + c];
        }
        const float n = static_cast<float>((y1 - y0) * (x1 - x0)) * 255.0f;
        for (int c = 0; c < 3; ++c)
          out[static_cast<std::size_t>(3 * (gy * gw + gx) + c)] = static_cast<float>(sum[c]) / n;
      }
    }
    return Status::Ok();
  }
  try {
    cv::dnn::blobFromImage(
        bgr, blob_, config_.scale,
        cv::Size(static_cast<int>(config_.input_width), static_cast<int>(config_.input_height)),
        cv::Scalar(config_.mean[0], config_.mean[1], config_.mean[2]), config_.swap_rb, false);
    net_.setInput(blob_);
    net_.forward(outputs_, with_map && !map_output_.empty() ? with_map_names_ : output_names_);
  } catch (const cv::Exception& e) {
    return Internal("backbone: forward pass failed: " + FirstLine(e.what()));
  }
  Pool(outputs_[0], out);
  return Status::Ok();
}

Status Backbone::SetMapOutput(const std::string& name) {
  if (name.empty() || name == config_.output) {
    map_output_.clear();
    return Status::Ok();
  }
  if (name == map_output_) return Status::Ok();
  if (thumbnail_) return InvalidArgument("backbone builtin:thumbnail has no output '" + name + "'");
  if (std::find(producible_.begin(), producible_.end(), name) == producible_.end()) {
    cv::Mat grey(static_cast<int>(config_.input_height), static_cast<int>(config_.input_width),
                 CV_8UC3, cv::Scalar(128, 128, 128));
    std::vector<cv::Mat> probe;
    try {
      cv::Mat blob = cv::dnn::blobFromImage(
          grey, config_.scale,
          cv::Size(static_cast<int>(config_.input_width), static_cast<int>(config_.input_height)),
          cv::Scalar(config_.mean[0], config_.mean[1], config_.mean[2]), config_.swap_rb, false);
      net_.setInput(blob);
      net_.forward(probe, std::vector<cv::String>{output_names_[0], LayerFor(net_, name)});
    } catch (const cv::Exception& e) {
      return InvalidArgument("model '" + path_ + "' cannot produce output '" + name + "' (" +
                             FirstLine(e.what()) + ")");
    }
    if (probe.size() != 2 || probe[1].empty() || probe[1].depth() != CV_32F || probe[1].dims != 4)
      return InvalidArgument("model '" + path_ + "': output '" + name + "' is not a float map");
    producible_.push_back(name);
  }
  map_output_ = name;
  with_map_names_ = {output_names_[0], LayerFor(net_, name)};
  return Status::Ok();
}

}  // namespace framescope::valuation
