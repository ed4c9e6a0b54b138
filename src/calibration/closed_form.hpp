// Closed-form pieces of the hand-eye calibration: the motion check, the linear (OpenCV) start
// and the pose correction a sample implies for given hand-eye transforms.
#pragma once

#include <string>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"

namespace pickcell::calibration {

struct MotionCheck {
  bool ok = false;
  std::string message;         ///< what was found, for the status message
  int significant_pairs = 0;   ///< pose pairs whose relative rotation exceeds the minimum
  double axis_spread_deg = 0;  ///< largest angle between two significant rotation axes
};

/// Checks that the recorded flange rotations turn about at least two non-parallel axes: the
/// relative rotations between pairs of poses larger than `min_rotation_deg` must have axes (as
/// lines, in the flange frame) at least `min_axis_angle_deg` apart. Without that, the
/// translation along the common axis is not observable.
MotionCheck checkMotion(const std::vector<geometry::Transform>& base_T_flange,
                        double min_rotation_deg = 2.0, double min_axis_angle_deg = 10.0);

struct ClosedForm {
  bool ok = false;
  std::string failure;
  geometry::Transform robot_T_camera = geometry::Transform::Identity();
  geometry::Transform robot_T_target = geometry::Transform::Identity();
  /// Samples (indices into the input) found inconsistent with the others and left out.
  std::vector<int> inconsistent;
};

/// The linear robot-world/hand-eye solution (cv::calibrateRobotWorldHandEye, Shah) from recorded
/// flange poses and per-view camera_T_target. No outlier handling.
ClosedForm closedFormHandEye(Mount mount, const std::vector<geometry::Transform>& base_T_flange,
                             const std::vector<geometry::Transform>& camera_T_target);

/// The same, made robust: after a first solution, samples whose implied pose correction is far
/// above the median (translation or rotation) are dropped and the solution recomputed.
ClosedForm robustClosedFormHandEye(Mount mount,
                                   const std::vector<geometry::Transform>& base_T_flange,
                                   const std::vector<geometry::Transform>& camera_T_target);

/// The correction D with base_T_flange_true = base_T_flange_recorded * D that makes the chain
/// reproduce `camera_T_target` exactly for the given hand-eye transforms.
geometry::Transform impliedCorrection(Mount mount, const geometry::Transform& base_T_flange,
                                      const geometry::Transform& robot_T_camera,
                                      const geometry::Transform& robot_T_target,
                                      const geometry::Transform& camera_T_target);

/// camera_T_target predicted by the chain for a (true) flange pose.
geometry::Transform chainCameraTTarget(Mount mount, const geometry::Transform& base_T_flange,
                                       const geometry::Transform& robot_T_camera,
                                       const geometry::Transform& robot_T_target);

}  // namespace pickcell::calibration
