// Pieces of the detector that are tested on their own. Not part of the public contract.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::vision::detail {

/// A grid detector's points in its own row-major labelling (rows x cols).
struct GridLabelling {
  std::vector<Eigen::Vector2d> points;
  bool ok = false;
  std::string failure;
};

/// Applies the order rule of detector.hpp to `points` (some row-major labelling of a rows x cols
/// grid of `target`, e.g. findCirclesGrid's) and returns them in objectPoints() order. `gray`
/// (optional) lets a chessboard's square colours decide where they can.
GridLabelling canonicalGridOrder(const std::vector<Eigen::Vector2d>& points,
                                 const TargetSpec& target, double ambiguity_margin_deg,
                                 const cv::Mat* gray = nullptr);

/// Refines coarse circle centres. `diameters_px` are rough blob diameters (<= 0: unknown).
/// `dark` is the feature polarity (dark circles on a light board). A centre that cannot be
/// refined (no clean window around it) is returned as given; `unrefined` (optional) counts them.
std::vector<Eigen::Vector2d> refineCircleCentres(const cv::Mat& gray,
                                                 const std::vector<Eigen::Vector2d>& coarse,
                                                 const std::vector<double>& diameters_px, bool dark,
                                                 CentreRefinement method, int* unrefined = nullptr);

/// AprilTag detection through ViSP (detector_apriltag_visp.cpp, compiled as C++17).
Detection detectAprilTags(const cv::Mat& gray, const TargetSpec& target);

}  // namespace pickcell::vision::detail
