// Uncertainty of a solved transform, as a labelled 6x6: per-axis standard deviations and the
// correlation matrix (after ROS-Industrial industrial_calibration's covariance analysis). The
// solver fills the raw covariance (PoseCovariance); labelCovariance() turns it into what a report
// shows. Pure functions, no I/O.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

namespace pickcell::calibration {

/// Covariance of a transform a_T_b's small error, in this order:
///   tx, ty, tz (mm): the origin of b, along a's axes;
///   rx, ry, rz (rad): a rotation vector applied on the left of the rotation,
///     R_true = exp([r]x) * R_estimate, i.e. about a's axes (through b's origin, since the
///     translation is the other three numbers). This is how the solver parameterises rotations
///     (ceres::QuaternionManifold).
using PoseCovariance = Eigen::Matrix<double, 6, 6>;

/// A transform's covariance with names: 1-sigma per axis and the correlation coefficients.
struct LabelledCovariance {
  bool available = false;  ///< false: the covariance could not be computed
  std::string transform;   ///< which transform, e.g. "base_T_camera"
  std::string frame;       ///< the frame whose axes tx ... rz are along, e.g. "base"
  /// Axis names with units, in PoseCovariance's order.
  std::array<std::string, 6> labels{"tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg"};
  /// Standard deviation per axis: mm for tx, ty, tz; deg for rx, ry, rz.
  Eigen::Matrix<double, 6, 1> sigma = Eigen::Matrix<double, 6, 1>::Zero();
  /// Correlation coefficients, symmetric, in [-1, 1], unit diagonal.
  Eigen::Matrix<double, 6, 6> correlation = Eigen::Matrix<double, 6, 6>::Identity();
};

/// Labels a raw covariance (PoseCovariance units: mm, rad). `transform` names it (a_T_b) and
/// `frame` is a, the frame its axes are along. A zero variance gets no correlations (0, 1 on
/// the diagonal); rounding is clamped to [-1, 1].
LabelledCovariance labelCovariance(const PoseCovariance& covariance, std::string transform,
                                   std::string frame);

/// sqrt(trace) of the translation block (mm) and of the rotation block (rad): the expected RMS
/// of the 3-D position error and of the rotation error angle.
double translationSigma(const PoseCovariance& covariance);
double rotationSigmaRad(const PoseCovariance& covariance);

/// A text table: a heading naming the transform and frame, then one row per axis with its
/// sigma and its correlations with the six axes. Ends with a newline; "" when not available.
std::string formatCovariance(const LabelledCovariance& covariance);

}  // namespace pickcell::calibration
