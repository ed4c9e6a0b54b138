// Hand-eye calibration by non-linear least squares on pixel reprojection error (the seed's 3.1).
//
// Both mounts are one chain. Eye-to-hand (camera fixed, target on the flange):
//   camera_T_target_i = inverse(base_T_camera) * base_T_flange_i * flange_T_target
// Eye-in-hand (camera on the flange, target fixed):
//   camera_T_target_i = inverse(flange_T_camera) * inverse(base_T_flange_i) * base_T_target
// The solver estimates the two unknown transforms (and optionally the intrinsics) from every
// detected point of every sample. It does no I/O and never throws on bad data: it reports a status.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration {

enum class Mount { kEyeToHand, kEyeInHand };
enum class IntrinsicsMode {
  kFixed,     ///< use the given intrinsics as they are
  kRefine,    ///< start from the given intrinsics and refine them with the hand-eye unknowns
  kEstimate,  ///< estimate from scratch from the same views (initial guess only for image size)
};

/// One (image, robot pose) pair after detection.
struct Sample {
  std::string name;                                ///< image path, for reports
  geometry::Transform base_T_flange;               ///< as the controller reported it (mm)
  std::vector<Eigen::Vector2d> image_points;       ///< detected points, pixels
  std::vector<int> object_indices;                 ///< index into the object points, per image point
};

struct Options {
  Mount mount = Mount::kEyeToHand;
  IntrinsicsMode intrinsics_mode = IntrinsicsMode::kRefine;
  /// Nominal or calibrated intrinsics; with kEstimate only width/height are needed.
  vision::CameraIntrinsics initial_intrinsics;
  /// Noise of the recorded robot poses (1 sigma per axis), used to weigh a per-sample pose
  /// correction against the pixels (errors-in-variables). 0 treats recorded poses as exact.
  double robot_sigma_mm = 0.1;
  double robot_sigma_deg = 0.02;
  /// Detector noise (1 sigma per coordinate), pixels.
  double pixel_sigma = 0.1;
  /// A sample whose implied robot pose error, in sigmas (Mahalanobis over 6 dof), exceeds this
  /// is flagged as an outlier and excluded.
  double outlier_sigma = 6.0;
  /// Estimate the robot noise level from the data (when there are enough samples) instead of
  /// trusting robot_sigma_*.
  bool estimate_robot_sigma = true;
  int threads = 0;  ///< 0: all cores
};

enum class Status {
  kSuccess,
  kTooFewSamples,          ///< fewer than 3 usable samples (or 6 to estimate intrinsics)
  kDegenerateMotion,       ///< rotations not about two non-parallel axes
  kInitialisationFailed,   ///< the closed-form start failed
  kNoConvergence,          ///< the solver did not converge
};

std::string_view statusName(Status status);

struct SampleReport {
  std::string name;
  bool outlier = false;
  double rms_px = 0;                ///< reprojection RMS of this sample at the solution
  double max_px = 0;
  double pose_correction_mm = 0;    ///< |estimated true flange pose - recorded|, mm
  double pose_correction_deg = 0;   ///< same, rotation angle, deg
  double pose_error_sigma = 0;      ///< the correction in sigmas (Mahalanobis, 6 dof)
};

struct Result {
  Status status = Status::kInitialisationFailed;
  std::string message;  ///< human-readable detail for a non-success status or warnings
  Mount mount = Mount::kEyeToHand;
  /// Eye-to-hand: base_T_camera and flange_T_target. Eye-in-hand: flange_T_camera and
  /// base_T_target. `robot_T_camera` is the camera in the robot link that holds it; `robot_T_target`
  /// the target in the other one.
  geometry::Transform robot_T_camera = geometry::Transform::Identity();
  geometry::Transform robot_T_target = geometry::Transform::Identity();
  vision::CameraIntrinsics camera;
  double rms_px = 0;  ///< over the inlier samples
  int samples_total = 0;
  int samples_used = 0;
  int outliers = 0;
  double robot_sigma_mm = 0;   ///< the robot noise level used (given or estimated)
  double robot_sigma_deg = 0;
  /// 1-sigma uncertainty of robot_T_camera's translation (mm) and rotation (deg) from the
  /// solver's covariance, 0 when unavailable.
  double camera_sigma_mm = 0;
  double camera_sigma_deg = 0;
  double solve_seconds = 0;
  int iterations = 0;
  std::vector<SampleReport> samples;  ///< in input order
};

/// Calibrates. `object_points` are the target's points in mm (vision::objectPoints()).
/// The result does not depend on the order of `samples`.
Result calibrate(const std::vector<Eigen::Vector3d>& object_points,
                 const std::vector<Sample>& samples, const Options& options);

}  // namespace pickcell::calibration
