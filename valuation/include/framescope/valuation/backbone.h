// Backbone features through OpenCV DNN: one forward pass per frame, the
// configured output layer globally average-pooled to a d-vector.
//
// Load errors name the key and the file: a missing model, a file that is not
// a model OpenCV can read, an output layer the model does not have.
//
// valuation.backbone.model = "builtin:thumbnail" needs no model: the feature
// is the frame shrunk to 16 x 15 pixels (d = 720, the default backbone's
// width). It is the "backbone excluded" case of BM_Pipeline and a cheap
// stand-in on boxes without a model; it sees colour and layout, not objects.
// Thread-safety: one thread per Backbone (OpenCV's Net is not reentrant).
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
  // forward pass is its own.
  Status Extract(const cv::Mat& bgr, std::span<float> out);

  std::size_t dim() const { return dim_; }
  const std::string& model_path() const { return path_; }

 private:
  Backbone() = default;
  config::BackboneConfig config_;
  std::string path_;
  cv::dnn::Net net_;
  cv::Mat blob_;
  std::vector<cv::Mat> outputs_;
  std::vector<cv::String> output_names_;
  std::size_t dim_ = 0;
  bool thumbnail_ = false;
};

// Resolves a model path from config against the models directory.
std::string ResolveModelPath(const std::string& model, const std::string& models_dir);

}  // namespace framescope::valuation
