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
PnpResult estimatePose(const CameraIntrinsics& camera,
                       const std::vector<Eigen::Vector3d>& object_points,
                       const Detection& detection);

}  // namespace pickcell::vision
