// Backbone features through OpenCV DNN: one forward pass per frame, the
// configured output layer globally average-pooled to a d-vector. The map
// before pooling stays readable until the next pass: the on-vehicle
// detection head (learning/) reads it, so one pass serves both.
//
// Load errors name the key and the file: a missing model, a file that is not
// a model OpenCV can read, an output layer the model does not have.
//
// valuation.backbone.model = "builtin:thumbnail" needs no model: the feature
// is the frame shrunk to 16 x 15 pixels (d = 720). It is the "backbone excluded" case of
// BM_Pipeline and a cheap stand-in on boxes without a model; it sees colour and layout, not
// objects. Thread-safety: one thread per Backbone (OpenCV's Net is not reentrant).
#pragma once

#include <opencv2/core/mat.hpp>
#include <opencv2/dnn/dnn.hpp>
#include <span>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"

namespace framescope::valuation {

class Backbone {
 public:
  // A relative config.model is looked up in `models_dir`.
  static Result<Backbone> Load(const config::BackboneConfig& config, const std::string& models_dir);

  // REQUIRES: out.size() == dim(); bgr is 8-bit, 3 channels. The input blob
  // and output buffers are reused; what OpenCV DNN allocates inside a
  // forward pass is its own. `with_map` false skips a separate map output
  // (SetMapOutput) on this pass: OpenCV then stops at the pooled output, so
  // a frame the head skips does not pay for the layers only the head reads.
  Status Extract(const cv::Mat& bgr, std::span<float> out, bool with_map = true);

  // Which output feature_map() is: "" or the configured output (the map
  // that is pooled), or another output of the same model, computed in the
  // same forward pass (the detection head's map: docs/learning.md). A name
  // the model cannot produce is an error naming it, and changes nothing.
  // Checked once per name with a forward pass on a grey frame.
  Status SetMapOutput(const std::string& name);
  const std::string& map_output() const {
    return map_output_.empty() ? config_.output : map_output_;
  }

  // The map output of the last successful Extract, NCHW float [1, C, H, W]
  // (H = W = 1 for an already pooled output); empty for builtin:thumbnail,
  // and after a pass with with_map false (before the first Extract: the
  // load-time probe's). It is the backbone's buffer: valid until the next
  // Extract, read it on this thread.
  const cv::Mat& feature_map() const {
    if (outputs_.empty()) return empty_;
    if (map_output_.empty()) return outputs_[0];
    return outputs_.size() > 1 ? outputs_[1] : empty_;
  }

  std::size_t dim() const { return dim_; }
  const std::string& model_path() const { return path_; }

 private:
  Backbone() = default;
  config::BackboneConfig config_;
  std::string path_;
  cv::dnn::Net net_;
  cv::Mat blob_;
  std::vector<cv::Mat> outputs_;
  std::vector<cv::String> output_names_;    // the pooled output
  std::vector<cv::String> with_map_names_;  // the pooled output, then map_output_
  std::string map_output_;                  // "" when the map is the pooled output
  std::vector<std::string> producible_;     // outputs SetMapOutput has checked
  cv::Mat empty_;
  std::size_t dim_ = 0;
  bool thumbnail_ = false;
};

// Resolves a model path from config against the models directory.
std::string ResolveModelPath(const std::string& model, const std::string& models_dir);

}  // namespace framescope::valuation
