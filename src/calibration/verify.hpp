// The accuracy check (the research report's 3.4, Table 1), done the way a robot user sees it: from
// an image of the target, predict where the flange is, and compare with where the controller says
// it is.
//
// Eye-to-hand: base_T_flange_pred = base_T_camera * camera_T_target * inverse(flange_T_target).
// Eye-in-hand: base_T_flange_pred = base_T_target * inverse(camera_T_target) *
//                                   inverse(flange_T_camera).
// Pure math: no I/O.
#pragma once

#include <string>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"

namespace pickcell::calibration {

/// Predicted minus recorded flange pose. x/y/z in the base frame (mm); roll/pitch/yaw are the
/// differences of the xyz_mm_rpy_deg angles of both, wrapped to [-180, 180) deg; position_mm is
/// the distance of the two origins and rotation_deg the angle of the relative rotation.
struct PoseError {
  double x_mm = 0, y_mm = 0, z_mm = 0;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
  double position_mm = 0;
  double rotation_deg = 0;
};

/// The flange pose implied by one camera_T_target measurement and the calibration.
/// `robot_T_camera`/`robot_T_target` as in calibration::Result.
geometry::Transform predictBaseTFlange(Mount mount, const geometry::Transform& robot_T_camera,
                                       const geometry::Transform& robot_T_target,
                                       const geometry::Transform& camera_T_target);

PoseError poseError(const geometry::Transform& base_T_flange_recorded,
                    const geometry::Transform& base_T_flange_predicted);

struct ErrorStats {
  int count = 0;
  PoseError max_abs;  ///< per component, the largest absolute value
  PoseError rms;      ///< per component, the root mean square
};

ErrorStats summarise(const std::vector<PoseError>& errors);

/// One checked sample, for reports.
struct VerifiedSample {
  std::string image;
  bool ok = false;
  std::string reason;  ///< why it was skipped, when !ok
  geometry::Transform recorded = geometry::Transform::Identity();
  geometry::Transform predicted = geometry::Transform::Identity();
  PoseError error;
  double pnp_rms_px = 0;
};

struct VerifyReport {
  std::string mode;         ///< "holdout" (a calibration file) or "leave_one_out"
  std::string calibration;  ///< the calibration file, holdout mode
  Mount mount = Mount::kEyeToHand;
  std::vector<VerifiedSample> samples;  ///< in dataset order, skipped ones included
  ErrorStats stats;                     ///< over the ok samples
};

/// Fills report.stats from the ok samples.
void finishReport(VerifyReport& report);

}  // namespace pickcell::calibration
