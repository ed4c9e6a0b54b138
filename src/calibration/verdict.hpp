// The calibration verdict: one number the PLC reads after a calibration, saying whether the
// result can be used and, if not, what the cell operator should change before recording again.
// judge() measures the solve (RMS, outliers, uncertainty, rotation and depth spread of the poses)
// and compares it with VerdictLimits. Pure functions, no I/O.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "calibration/covariance.hpp"
#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"

namespace pickcell::calibration {

/// The values are the register contents: append only, never renumber.
enum class Verdict : std::uint16_t {
  kOk = 0,
  kTooFewSamples = 1,
  kInsufficientRotation = 2,
  kInsufficientDepthSpread = 3,
  kTooManyOutliers = 4,
  kPoorDetection = 5,
  kFailed = 6,
};

/// "ok", "too_few_samples", "insufficient_rotation", "insufficient_depth_spread",
/// "too_many_outliers", "poor_detection", "failed".
std::string_view verdictName(Verdict verdict);
/// What to do about it, in a sentence or two for the PLC programmer.
std::string_view verdictAdvice(Verdict verdict);
/// Every verdict, in register order.
std::vector<Verdict> allVerdicts();

struct VerdictLimits {
  int min_samples = 15;               ///< inlier samples
  double max_rms_px = 1.0;            ///< reprojection RMS over the inliers
  double max_outlier_fraction = 0.2;  ///< outliers / samples the solver used or flagged
  /// An inlier whose pose error exceeds this many sigmas (Options::outlier_sigma's default)
  /// counts as an outlier too: calibrate() flags at most a fifth of the samples, so with more
  /// gross errors the rest stay among its inliers (and bend the solution by millimetres).
  double outlier_sigma = 6.0;
  /// (largest - smallest) / mean camera distance of the target origin over the inliers.
  double min_depth_spread_ratio = 0.1;
  /// Largest rotation between two inlier flange poses.
  double min_rotation_spread_deg = 20;
};

struct Judgement {
  Verdict verdict = Verdict::kFailed;
  std::string reason;  ///< names the measured number and the limit it failed (or the numbers)
  double rms_px = 0;
  /// Largest per-axis 1 sigma of robot_T_camera: translation (mm) and rotation (deg); 0 when
  /// the covariance is not available.
  double sigma_mm = 0;
  double sigma_deg = 0;
  double predicted_error_mm = 0;  ///< see predictedPickErrorMm(); 0 without a covariance
  int used = 0;
  int outliers = 0;  ///< flagged by the solver
  /// Inliers whose pose error exceeds limits.outlier_sigma: outliers the solver did not flag.
  int unflagged_outliers = 0;
  double depth_spread_ratio = 0;
  double rotation_spread_deg = 0;
};

/// The 1-sigma error of a point of the working volume located through the camera, eye-to-hand:
/// the maximum over the 8 corners and the centre of the base-frame box [box_min, box_max] (mm)
/// of sqrt(largest eigenvalue of J S J^T), with S the covariance of base_T_camera rebuilt from
/// its sigmas and correlations (covariance.hpp: translation of the camera origin, then a left
/// rotation vector about the base axes) and J = [I, -[p - t_camera]x] the motion of the point p
/// for a small error of the camera pose (dp = dt + dr x (p - t_camera)). Only means something
/// for base_T_camera; judge() uses the translation sigma instead for eye-in-hand. 0 when the
/// covariance is not available.
double predictedPickErrorMm(const LabelledCovariance& base_T_camera_covariance,
                            const geometry::Transform& base_T_camera,
                            const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max);

/// Judges a calibrate() result on its `samples` (the same vector, input order). The box is the
/// working volume in the base frame for predictedPickErrorMm(); eye-in-hand it is ignored (the
/// camera moves with the flange, so a base-frame box does not say where the parts are relative
/// to it) and predicted_error_mm is sigma_mm: the camera origin's own uncertainty, without the
/// rotation error times the working distance.
///
/// The spreads are measured over the inlier samples (used and not outliers), with the recorded
/// flange poses and the solved transforms:
///   depth_spread_ratio = (max z - min z) / mean z of the target origin in the camera, from
///     camera_T_target_i = inverse(base_T_camera) * base_T_flange_i * flange_T_target
///     (eye-in-hand: inverse(flange_T_camera) * inverse(base_T_flange_i) * base_T_target);
///   rotation_spread_deg = the largest rotation angle between two flange poses (the same angle
///     as between their camera_T_target, the chain being rigid).
///
/// Decision, first match wins:
///   1. status kTooFewSamples                            -> kTooFewSamples
///   2. status kDegenerateMotion                         -> kInsufficientRotation
///   3. any other status but kSuccess                    -> kFailed
///   4. used < min_samples                               -> kTooFewSamples
///   5. rms_px > max_rms_px                              -> kPoorDetection
///   6. outliers + unflagged_outliers > max_outlier_fraction * (used + outliers)
///                                                       -> kTooManyOutliers
///   7. rotation_spread_deg < min_rotation_spread_deg    -> kInsufficientRotation
///   8. depth_spread_ratio < min_depth_spread_ratio      -> kInsufficientDepthSpread
///   9. otherwise                                        -> kOk
/// The sample count is checked after the status because a failed solve reports no used samples
/// (its status says more).
Judgement judge(const Result& result, const std::vector<Sample>& samples,
                const VerdictLimits& limits, const Eigen::Vector3d& box_min,
                const Eigen::Vector3d& box_max);

}  // namespace pickcell::calibration
