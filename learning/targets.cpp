#include "framescope/learning/targets.h"

#include <algorithm>
#include <cmath>

namespace framescope::learning {

float GaussianRadius(float height, float width, float min_overlap) {
  // CenterNet's three cases: both corners inside, both outside, one each.
  const float b1 = height + width;
  const float c1 = width * height * (1 - min_overlap) / (1 + min_overlap);
  const float r1 = (b1 + std::sqrt(b1 * b1 - 4 * c1)) / 2;
  const float b2 = 2 * (height + width);
  const float c2 = (1 - min_overlap) * width * height;
  const float r2 = (b2 + std::sqrt(b2 * b2 - 16 * c2)) / 2;
  const float a3 = 4 * min_overlap;
  const float b3 = -2 * min_overlap * (height + width);
  const float c3 = (min_overlap - 1) * width * height;
  const float r3 = (b3 + std::sqrt(b3 * b3 - 4 * a3 * c3)) / 2;
  return std::max(0.0f, std::min({r1, r2, r3}));
}

namespace {

// Edge distances: one unit is `unit_x` cells across, `unit_y` cells down.
struct EdgeUnits {
  float unit_x = 0, unit_y = 0;
};

Targets Encode(std::span<const Box> boxes, std::span<const int> classes, int grid_width,
               int grid_height, int frame_width, int frame_height, const EdgeUnits* edges) {
  Targets t;
  const int cells = grid_width * grid_height;
  t.heat = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(classes.size()), cells);
  if (grid_width <= 0 || grid_height <= 0 || frame_width <= 0 || frame_height <= 0) return t;
  const float sx = static_cast<float>(frame_width) / static_cast<float>(grid_width);
  const float sy = static_cast<float>(frame_height) / static_cast<float>(grid_height);
  std::vector<float> owner_area(static_cast<std::size_t>(cells) * classes.size(), 0.0f);
  for (const Box& b : boxes) {
    const auto it = std::find(classes.begin(), classes.end(), b.class_id);
    if (it == classes.end()) continue;
    const int k = static_cast<int>(it - classes.begin());
    const float x1 = std::clamp(b.x1, 0.0f, static_cast<float>(frame_width));
    const float x2 = std::clamp(b.x2, 0.0f, static_cast<float>(frame_width));
    const float y1 = std::clamp(b.y1, 0.0f, static_cast<float>(frame_height));
    const float y2 = std::clamp(b.y2, 0.0f, static_cast<float>(frame_height));
    if (x2 - x1 < 1 || y2 - y1 < 1) continue;
    const float cx = (x1 + x2) / 2 / sx, cy = (y1 + y2) / 2 / sy;
    const float w = (x2 - x1) / sx, h = (y2 - y1) / sy;
    const int ix = std::clamp(static_cast<int>(cx), 0, grid_width - 1);
    const int iy = std::clamp(static_cast<int>(cy), 0, grid_height - 1);
    const int r = static_cast<int>(GaussianRadius(h, w));
    const float sigma = static_cast<float>(2 * r + 1) / 6.0f;
    for (int y = std::max(0, iy - r); y <= std::min(grid_height - 1, iy + r); ++y) {
      for (int x = std::max(0, ix - r); x <= std::min(grid_width - 1, ix + r); ++x) {
        const float d2 = static_cast<float>((x - ix) * (x - ix) + (y - iy) * (y - iy));
        const float g = std::exp(-d2 / (2 * sigma * sigma));
        float& cell = t.heat(k, y * grid_width + x);
        cell = std::max(cell, g);
      }
    }
    const int cell = iy * grid_width + ix;
    float& area =
        owner_area[static_cast<std::size_t>(cell) * classes.size() + static_cast<std::size_t>(k)];
    RegressionTarget target;
    target.cell = cell;
    target.class_index = k;
    if (edges) {
      target.value[0] = (static_cast<float>(ix) - x1 / sx) / edges->unit_x;
      target.value[1] = (static_cast<float>(iy) - y1 / sy) / edges->unit_y;
      target.value[2] = (x2 / sx - static_cast<float>(ix)) / edges->unit_x;
      target.value[3] = (y2 / sy - static_cast<float>(iy)) / edges->unit_y;
    } else {
      target.value[0] = std::log(w);
      target.value[1] = std::log(h);
      target.value[2] = cx - static_cast<float>(ix);
      target.value[3] = cy - static_cast<float>(iy);
    }
    if (area == 0) {
      t.regression.push_back(target);
      area = w * h;
    } else if (w * h > area) {
      for (auto& existing : t.regression)
        if (existing.cell == cell && existing.class_index == k) existing = target;
      area = w * h;
    }
  }
  t.positives = static_cast<int>((t.heat.array() >= 1.0f).count());
  return t;
}

}  // namespace

Targets EncodeTargets(std::span<const Box> boxes, std::span<const int> classes, int grid_width,
                      int grid_height, int frame_width, int frame_height) {
  return Encode(boxes, classes, grid_width, grid_height, frame_width, frame_height, nullptr);
}

Targets EncodeTargets(std::span<const Box> boxes, const DetectionHead& head, int grid_width,
                      int grid_height, int frame_width, int frame_height) {
  if (head.box_encoding() == BoxEncoding::kLogSizeOffset || grid_width <= 0 || grid_height <= 0)
    return Encode(boxes, head.class_ids(), grid_width, grid_height, frame_width, frame_height,
                  nullptr);
  // A unit of box_unit_px input pixels, in cells of (input / grid) pixels.
  EdgeUnits units;
  units.unit_x = head.box_unit_px() * static_cast<float>(grid_width) /
                 static_cast<float>(std::max(1, head.backbone().input_width));
  units.unit_y = head.box_unit_px() * static_cast<float>(grid_height) /
                 static_cast<float>(std::max(1, head.backbone().input_height));
  return Encode(boxes, head.class_ids(), grid_width, grid_height, frame_width, frame_height,
                &units);
}

}  // namespace framescope::learning
