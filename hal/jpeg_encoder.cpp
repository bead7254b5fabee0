#include "framescope/hal/jpeg_encoder.h"

#include <opencv2/imgcodecs.hpp>
#include <string>

namespace framescope::hal {

Status EncodeJpeg(const cv::Mat& bgr, int quality, std::vector<std::uint8_t>& out) {
  try {
    const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, quality};
    if (!cv::imencode(".jpg", bgr, out, params))
      return Internal("JPEG encoding failed (" + std::to_string(bgr.cols) + "x" +
                      std::to_string(bgr.rows) + " image)");
  } catch (const cv::Exception& e) {
    return Internal(std::string("JPEG encoding failed: ") + e.what());
  }
  return Status::Ok();
}

Status EncodeFrame(const Frame& frame, int quality, std::vector<std::uint8_t>& out) {
  if (!frame.jpeg.empty()) {
    out.assign(frame.jpeg.begin(), frame.jpeg.end());  // as the camera encoded it
    return Status::Ok();
  }
  return EncodeJpeg(frame.bgr, quality, out);
}

}  // namespace framescope::hal
