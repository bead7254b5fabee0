// CenterNet training targets on the head's grid (Zhou et al., "Objects as
// Points", 2019): each box puts a Gaussian peak of 1 at the cell holding its
// centre on its class's heatmap (radius from the box size so that a box
// shifted within the radius keeps IoU >= 0.7 with it; heatmaps combine by
// max), and that cell gets the regression target (log w, log h, dx, dy) in
// cells (or the head's edge distances). Boxes of classes the head does not have are ignored; boxes
// smaller than a pixel are ignored. When two boxes of one class share a centre cell, the larger (by
// area) keeps the regression target.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "framescope/learning/box.h"
#include "framescope/learning/head.h"

namespace framescope::learning {

struct RegressionTarget {
  int cell = 0;
  int class_index = 0;
  float value[4] = {0, 0, 0, 0};
};

struct Targets {
  Eigen::MatrixXf heat;  // classes x cells, in [0, 1]
  std::vector<RegressionTarget> regression;
  int positives = 0;  // cells where heat == 1
};

// classes: the head's class ids, in its order; boxes in log-size-offset
// form (BoxEncoding).
Targets EncodeTargets(std::span<const Box> boxes, std::span<const int> classes, int grid_width,
                      int grid_height, int frame_width, int frame_height);

// The targets of `head`: its classes, and its box encoding (edge distances
// are measured from the centre cell's corner point, in the head's
// box_unit_px input pixels).
Targets EncodeTargets(std::span<const Box> boxes, const DetectionHead& head, int grid_width,
                      int grid_height, int frame_width, int frame_height);

// CenterNet's gaussian_radius (in cells) for a box of h x w cells.
float GaussianRadius(float height, float width, float min_overlap = 0.7f);

}  // namespace framescope::learning
