// Pose of a target from one image (the research report's 3.2): camera_T_target by PnP.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"

namespace pickcell::vision {

struct PnpResult {
  bool ok = false;
  std::string failure;
  geometry::Transform camera_T_target = geometry::Transform::Identity();  ///< mm
  double rms_px = 0;  ///< reprojection RMS at the solution
};

/// Initial pose by ViSP's vpPose (or OpenCV's solvePnP where it is better), refined by
/// non-linear least squares on the reprojection error through the full distortion model.
/// `circle_radius_mm` > 0 (circle grids, featureRadiusMm): the refinement predicts each circle's
/// image centre, not its projected centre (circleImageCentreShift in camera_model.hpp), and the
/// RMS is of those image centres.
PnpResult estimatePose(const CameraIntrinsics& camera,
                       const std::vector<Eigen::Vector3d>& object_points,
                       const Detection& detection, double circle_radius_mm = 0);

/// The radius (mm) whose perspective shift estimatePose and the calibration model: half the
/// diameter for circle grids, 0 for point features (chessboard corners, tag corners).
double featureRadiusMm(const TargetSpec& target);

}  // namespace pickcell::vision
