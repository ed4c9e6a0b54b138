// Which robot poses to record for an eye-to-hand calibration (camera fixed, board on the flange).
//
// The research report's largest error, 14.1 mm, was along the camera's depth: its poses lacked
// spread along that axis. planPoses() picks poses that a rough cell description says are usable
// (the whole board in the image, large enough to measure, facing the camera, the flange inside the
// robot's reach) and spreads them over the whole usable depth range, over tilts about two axes and
// over turns about the board normal. suggestOrder() says which candidates to record next, given
// what was already recorded and, after a solve, the uncertainty it reported. Pure math, no I/O;
// deterministic for a seed.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calibration/covariance.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::calibration {

struct PlanRequest {
  vision::CameraIntrinsics camera;  ///< the lens (datasheet values are fine)
  geometry::Transform base_T_camera = geometry::Transform::Identity();    ///< rough, mm
  vision::TargetSpec target;                                              ///< the board
  geometry::Transform flange_T_target = geometry::Transform::Identity();  ///< rough guess
  /// The box the flange origin may reach, base frame, mm (each component min <= max).
  Eigen::Vector3d reach_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d reach_max = Eigen::Vector3d::Zero();
  int count = 30;
  double margin_px = 0;      ///< free border around the board's points; 0: 5 % of the smaller side
  double max_tilt_deg = 35;  ///< board normal away from the optical axis, (0, 80]
  unsigned seed = 1;
};

struct PlannedPose {
  geometry::Transform base_T_flange = geometry::Transform::Identity();    ///< to send the robot
  geometry::Transform camera_T_target = geometry::Transform::Identity();  ///< what it should show
  double depth_mm = 0;  ///< z of the board's centre in the camera frame
  double tilt_deg = 0;  ///< angle between the board normal and the optical axis
  double turn_deg = 0;  ///< turn about the board normal (0: board x along image right)
};

struct Plan {
  bool ok = false;
  /// Why there is no plan (what limits it), or a one-line summary of the plan.
  std::string message;
  /// In walking order (nearest neighbour by flange position and rotation). With ok = false, the
  /// poses that could be found, if any.
  std::vector<PlannedPose> poses;
  /// The depths (board centre, mm) at which some pose is usable in this cell: the range the
  /// planned depths are stratified over. 0 when no depth is.
  double depth_min_mm = 0;
  double depth_max_mm = 0;
};

/// Plans `count` poses. Each: every board point projects (full lens model) at least margin_px
/// inside the image; the board's image extent (larger side of its points' bounding box) is at
/// least a quarter of the smaller image side, and each point is at least 8 px from its nearest
/// neighbour; the board normal is within max_tilt_deg of the optical axis; the flange origin is
/// inside the reach box; poses differ by 5 mm or 2 deg at least. Boards whose point order the
/// detector reads from their appearance (detector.hpp) keep their imaged x axis within 65 deg of
/// image right (20 for square symmetric grids) and turn at most 52 (16) deg.
/// The set: the usable depth range found by scanning (48 depths, then bisection at both ends),
/// depths stratified over it; tilt directions on a golden-angle sequence; tilt sizes
/// (area-uniform over the tilt disc) and turns (-60..60 deg) stratified and shuffled. A slot
/// that cannot keep its angles keeps its depth and gives up turn first, then tilt. Poses in
/// walkingOrder() from the centre of the reach box. Deterministic for a seed.
/// ok = false, with what limits it in `message`: a bad request; no usable depth (box behind the
/// camera, outside its view, too near for the board to fit, too far for it to be large enough;
/// a board that fits nowhere); usable depths spanning under 10 % of their mean (too little depth
/// spread for a plan); fewer than `count` poses found.
Plan planPoses(const PlanRequest& request);

/// One line: count, depth range with its spread as a fraction of the mean depth, tilt and turn
/// ranges; a warning when the depth spread is under 30 % of the mean.
std::string planSummary(const std::vector<PlannedPose>& poses);

/// An order a robot can walk: starting at the pose whose flange origin is nearest `start_base`
/// (mm, base frame), always on to the nearest pose not yet visited, measured as flange travel
/// plus 5 mm per degree of flange rotation (turning the wrist takes time too). Indices into
/// `poses`, each once.
std::vector<std::size_t> walkingOrder(const std::vector<PlannedPose>& poses,
                                      const Eigen::Vector3d& start_base);

/// Which candidates to record next, best first (every index of `candidates` once).
///
/// Greedy farthest-point order: the first step, with nothing captured, takes the candidate that
/// faces the camera most squarely; each step takes the candidate farthest from everything captured
/// or already taken, in the distance
///   d^2 = w_depth * (depth difference / s_depth)^2 + w_rot * (rotation difference / 20 deg)^2,
/// s_depth a quarter of the candidates' depth range (at least 50 mm); the rotation difference is
/// the angle of the relative rotation. Without a covariance w_depth = w_rot = 1. With one (after
/// a solve whose verdict was not ok) the largest axis of base_T_camera's predicted error decides
/// (rotations scaled to mm by the mean depth, the lever arm of an angle error):
/// - a translation axis u: w_depth = (u . optical axis)^2, since depth trades against the focal
///   length and only a spread of depths separates them (extreme depths first); the rest goes to
///   w_rot, with only the part of the relative rotation about axes perpendicular to u counted
///   (a rotation moves the lever arm across its own axis, never along it);
/// - a rotation axis a: w_depth = 0, w_rot = 1, counting the relative rotation about axes
///   perpendicular to a (motions about a leave a rotation about a undetermined).
/// The captured poses' depths need flange_T_target, which is read from the candidates (each
/// carries base_T_flange and camera_T_target of the plan). Empty candidates: empty result.
std::vector<std::size_t> suggestOrder(
    const std::vector<PlannedPose>& candidates,
    const std::vector<geometry::Transform>& captured_base_T_flange,
    const geometry::Transform& base_T_camera,
    const std::optional<LabelledCovariance>& base_T_camera_covariance);

}  // namespace pickcell::calibration
