// A backbone feature map as the head reads it: C x H x W floats, row-major
// (OpenCV DNN's NCHW output without the batch axis). Not owning.
#pragma once

#include <cstddef>

namespace framescope::learning {

struct FeatureMapView {
  const float* data = nullptr;
  int channels = 0;
  int height = 0;  // grid rows
  int width = 0;   // grid columns
  std::size_t cells() const {
    return static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  }
  bool empty() const { return data == nullptr || channels <= 0 || height <= 0 || width <= 0; }
};

}  // namespace framescope::learning
