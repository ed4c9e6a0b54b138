// Finds a target's feature points in a greyscale image with sub-pixel accuracy.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "vision/target.hpp"

namespace pickcell::vision {

struct Detection {
  bool found = false;
  /// Why the target was not used, when found is false (not found, ambiguous order, ...).
  std::string failure;
  std::vector<Eigen::Vector2d> image_points;  ///< pixels
  std::vector<int> object_indices;            ///< index into objectPoints(target), per image point
};

/// Detects the target in an 8-bit greyscale image. Dark-on-light and light-on-dark both work.
/// A symmetric grid or chessboard whose point order cannot be told from its 180-degree rotation
/// comes back not found, with the reason, rather than with a possibly flipped order.
Detection detectTarget(const cv::Mat& gray, const TargetSpec& target);

}  // namespace pickcell::vision
