// The oracle's detector: CenterNet-MobileNetV3 (COCO, 80 classes;
// docs/models.md) run by OpenCV DNN, decoded as CenterNet does:
//   input 512x512 RGB 0..255; heatmaps `keypoints` [80, 128, 128] on a
//   stride-4 grid; a peak is a cell equal to the maximum of its 3x3
//   neighbourhood and at least `score_threshold`; the best `max_detections`
//   peaks over all classes become boxes (x1, y1, x2, y2) =
//   (4x - wh0, 4y - wh1, 4x + wh2, 4y + wh3) in input pixels, scaled to the
//   image and clipped to it; then class-wise NMS at `nms_iou`.
//
// Thread-safety: a Detector is used by one thread at a time (cv::dnn::Net
// keeps per-call state); the server gives every worker its own.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/oracle/oip.h"

namespace cv {
class Mat;
}

namespace framescope::oracle {

struct DetectorOptions {
  std::string model_path;  // centernet.onnx
  float score_threshold = 0.3f;
  float nms_iou = 0.5f;
  int max_detections = 100;
  // A JPEG declaring more pixels is refused before it is decoded (8K UHD is
  // 33 million): a tiny file must not cost a decoder's gigabyte.
  std::int64_t max_image_pixels = 40'000'000;
  // Detector::version() of an earlier Load of the same file; empty: Load
  // hashes the file (the server hashes once for all its workers).
  std::string version;
};

class Detector {
 public:
  static Result<std::unique_ptr<Detector>> Load(const DetectorOptions& options);
  ~Detector();

  // Detections in `image`'s pixels, best first, with Detection::image = 0.
  std::vector<Detection> Detect(const cv::Mat& bgr);
  // Decodes a JPEG first; kCorrupt, naming why, when it is not one, is
  // truncated, or has more than max_image_pixels (base/jpeg_size.h,
  // CheckedJpegSize; nothing is decoded then).
  Result<std::vector<Detection>> DetectEncoded(std::span<const std::uint8_t> bytes);

  // "centernet-mbv3-<first 12 hex digits of the model file's sha256>".
  const std::string& version() const { return version_; }

 private:
  class Impl;
  Detector(std::unique_ptr<Impl> impl, std::string version);
  std::unique_ptr<Impl> impl_;
  std::string version_;
};

// Intersection over union of two boxes (0 when either is empty).
float Iou(const Detection& a, const Detection& b);

}  // namespace framescope::oracle
