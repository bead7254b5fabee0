// Frames to JPEG: what the pipeline stores when a frame is selected, and
// what the evaluation caches. One place for OpenCV's encoder, its quality
// parameter and its failures, so both write the same bytes.
// Thread-safety: reentrant; `out` is the caller's.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/hal/frame.h"

namespace framescope::hal {

// `bgr` (8-bit, 3 channels) as a baseline JPEG at `quality` (1-100, as
// store.jpeg_quality) into `out`, which keeps its capacity. kInternal when
// OpenCV cannot encode it (an empty or malformed image).
Status EncodeJpeg(const cv::Mat& bgr, int quality, std::vector<std::uint8_t>& out);

// A frame as it is stored: the camera's own JPEG byte for byte when it sent
// one (MJPEG), else its pixels encoded at `quality`.
Status EncodeFrame(const Frame& frame, int quality, std::vector<std::uint8_t>& out);

}  // namespace framescope::hal
