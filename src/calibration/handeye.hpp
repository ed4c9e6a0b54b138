// Hand-eye calibration by non-linear least squares on pixel reprojection error (the research
// report's 3.1).
//
// Both mounts are one chain. Eye-to-hand (camera fixed, target on the flange):
//   camera_T_target_i = inverse(base_T_camera) * base_T_flange_i * flange_T_target
// Eye-in-hand (camera on the flange, target fixed):
//   camera_T_target_i = inverse(flange_T_camera) * inverse(base_T_flange_i) * base_T_target
// The solver estimates the two unknown transforms (and optionally the intrinsics) from every
// detected point of every sample. It does no I/O and never throws on bad data: it reports a status.
//
// Errors-in-variables: the recorded flange poses are measurements too. Each sample gets a 6-dof
// correction D_i (rotation vector, translation; acting in the recorded flange frame),
//   base_T_flange_true_i = base_T_flange_recorded_i * D_i,
// with a prior of robot_sigma_deg / robot_sigma_mm per axis, solved jointly with the pixels
// (weighted by pixel_sigma). robot_sigma_mm = robot_sigma_deg = 0 treats the records as exact.
//
// Pipeline (the steps of calibrate()): validate the options; 1. keep the usable samples (>= 4
// points; >= 3 samples, 6 for kEstimate) in a canonical order, with rotations about two
// non-parallel axes; 2. the intrinsics start (given, or Zhang from the views) and PnP per view;
// 3. the closed form (OpenCV Shah) with a median consistency check; 4. the bundle from there;
// 5. a solve with robust losses, flagging samples whose correction exceeds outlier_sigma (or whose
// RMS is far above the typical); 6. re-solve on the inliers, re-estimating the noise levels by
// variance components, re-test the excluded samples (pixels alone) and repeat until the inlier
// set is stable; 7. the covariance and the reports.
// Samples are processed in a canonical order, so the result does not depend on input order.
#pragma once

#include <atomic>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calibration/covariance.hpp"
#include "geometry/mount.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration {

using geometry::Mount;
enum class IntrinsicsMode {
  kFixed,     ///< use the given intrinsics as they are
  kRefine,    ///< start from the given intrinsics and refine them with the hand-eye unknowns
  kEstimate,  ///< estimate from scratch from the same views (initial guess only for image size)
};

/// One (image, robot pose) pair after detection.
struct Sample {
  std::string name;                           ///< image path, for reports
  geometry::Transform base_T_flange;          ///< as the controller reported it (mm)
  std::vector<Eigen::Vector2d> image_points;  ///< detected points, pixels
  std::vector<int> object_indices;            ///< index into the object points, per image point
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
  /// Estimate the robot and pixel noise levels from the data (variance components, with >= 10
  /// inlier samples) instead of trusting robot_sigma_* and pixel_sigma; the given values are
  /// the start. Outliers are then judged against the estimated levels.
  bool estimate_robot_sigma = true;
  /// Flag and exclude samples inconsistent with the rest (see outlier_sigma). Off: every usable
  /// sample is used with a plain least-squares loss.
  bool reject_outliers = true;
  /// Refine k3 with kRefine/kEstimate. Off by default: k3 is poorly observed unless the views
  /// fill the image corners, and a free k3 then trades against k1/k2.
  bool refine_k3 = false;
  /// Circle-grid targets: the circles' radius (mm). The residuals then compare each detected
  /// centre with the centre of the circle's predicted image, which perspective moves off the
  /// projected centre (vision::circleImageCentreShift); leaving it out biases the camera's
  /// depth by about 0.1 mm at 1 m. 0 (the default): point features (chessboards, tags).
  double circle_radius_mm = 0;
  int max_iterations = 100;  ///< per Ceres solve
  int threads = 0;           ///< 0: all cores
  /// When set and it becomes true, the running solve stops at its next iteration and
  /// calibrate() returns kCancelled (a daemon shutting down does not wait for a long solve).
  const std::atomic<bool>* cancel = nullptr;
};

enum class Status {
  kSuccess,
  kTooFewSamples,         ///< fewer than 3 usable samples (or 6 to estimate intrinsics)
  kDegenerateMotion,      ///< rotations not about two non-parallel axes
  kInitialisationFailed,  ///< bad options, PnP / intrinsics start or closed form failed
  kNoConvergence,         ///< the solver did not converge
  kCancelled,             ///< Options::cancel became true; no result
};

std::string_view statusName(Status status);

struct SampleReport {
  std::string name;
  /// False when the sample could not be used at all (too few points, bad indices, PnP failed);
  /// `note` says why. Unusable samples are not outliers.
  bool used = true;
  std::string note;
  bool outlier = false;  ///< excluded as inconsistent with the other samples
  double rms_px = 0;     ///< reprojection RMS of this sample at the solution
  double max_px = 0;
  /// |estimated true flange pose - recorded|, mm. For an outlier: the error its image alone
  /// implies (not shrunk by the prior).
  double pose_correction_mm = 0;
  double pose_correction_deg = 0;  ///< same, rotation angle, deg
  double pose_error_sigma = 0;     ///< the correction in sigmas (Mahalanobis, 6 dof)
  /// The correction itself: base_T_flange_true = base_T_flange_recorded * pose_correction.
  geometry::Transform pose_correction = geometry::Transform::Identity();
};

struct Result {
  Status status = Status::kInitialisationFailed;
  std::string message;  ///< human-readable detail for a non-success status or warnings
  Mount mount = Mount::kEyeToHand;
  /// Eye-to-hand: base_T_camera and flange_T_target. Eye-in-hand: flange_T_camera and
  /// base_T_target. `robot_T_camera` is the camera in the robot link that holds it;
  /// `robot_T_target` the target in the other one.
  geometry::Transform robot_T_camera = geometry::Transform::Identity();
  geometry::Transform robot_T_target = geometry::Transform::Identity();
  vision::CameraIntrinsics camera;
  double rms_px = 0;  ///< RMS point distance (pixels) over the inlier samples
  int samples_total = 0;
  int samples_used = 0;
  int outliers = 0;
  double robot_sigma_mm = 0;  ///< the robot noise level used (given or estimated)
  double robot_sigma_deg = 0;
  double pixel_sigma = 0;  ///< the detector noise level used (given or estimated)
  /// 1-sigma uncertainty of robot_T_camera's translation (mm) and rotation (deg) from the
  /// solver's covariance, 0 when unavailable. Each is sqrt(trace) of the 3x3 covariance, i.e.
  /// the expected RMS of the 3-D position error and of the rotation error angle.
  double camera_sigma_mm = 0;
  double camera_sigma_deg = 0;
  /// The same uncertainty per axis, with correlations (see covariance.hpp for the axes):
  /// robot_T_camera's (base_T_camera, or flange_T_camera eye-in-hand) and robot_T_target's
  /// (flange_T_target, or base_T_target). `available` is false when camera_sigma_* are 0.
  LabelledCovariance camera_covariance;
  LabelledCovariance target_covariance;
  double solve_seconds = 0;  ///< wall-clock time of calibrate()
  /// CPU time of the process during calibrate(), all threads (so also any other thread of the
  /// caller's process running meanwhile): the work done, independent of the machine's load.
  double cpu_seconds = 0;
  int iterations = 0;
  std::vector<SampleReport> samples;  ///< in input order
};

/// Ceres logs through glog, which writes to stderr when the program has not set it up: one
/// solve that meets a singular step prints a line per iteration, a failed evaluation about a
/// hundred. calibrate() reports the solver's outcome in Result::status and message instead, so
/// this lets only glog's fatal messages through (glog's own process-wide setting, set once).
/// calibrate() calls it; a program whose other threads use Ceres (vision's PnP) calls it first,
/// before they start.
void quietSolverLog();

/// Calibrates. `object_points` are the target's points in mm (vision::objectPoints()).
/// The result does not depend on the order of `samples`.
Result calibrate(const std::vector<Eigen::Vector3d>& object_points,
                 const std::vector<Sample>& samples, const Options& options);

}  // namespace pickcell::calibration
