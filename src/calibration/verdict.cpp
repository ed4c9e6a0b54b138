#include "calibration/verdict.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

#include <Eigen/Eigenvalues>

#include "calibration/closed_form.hpp"

namespace pickcell::calibration {
namespace {

using Matrix6 = Eigen::Matrix<double, 6, 6>;

// Numbers in reasons: three significant digits is what a person compares with a limit.
std::string num(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", value);
  return text;
}

std::string percent(double fraction) {
  return num(100.0 * fraction) + " %";
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// S = D C D in the solver's units (mm, rad), from the labelled sigmas (mm, deg).
Matrix6 rebuiltCovariance(const LabelledCovariance& covariance) {
  Eigen::Matrix<double, 6, 1> sd = covariance.sigma;
  for (int k = 3; k < 6; ++k) sd(k) = geometry::degToRad(sd(k));
  return sd.asDiagonal() * covariance.correlation * sd.asDiagonal();
}

// 1 sigma along the worst direction of a point at `offset` from the camera origin.
double pointSigma(const Matrix6& covariance, const Eigen::Vector3d& offset) {
  Eigen::Matrix<double, 3, 6> jacobian;
  jacobian.leftCols<3>().setIdentity();
  jacobian.rightCols<3>() = -skew(offset);  // dr x d = -[d]x dr
  const Eigen::Matrix3d point_covariance = jacobian * covariance * jacobian.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(point_covariance,
                                                             Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(0.0, eigen.eigenvalues().maxCoeff()));
}

struct Spreads {
  double depth_ratio = 0;
  double rotation_deg = 0;
};

bool isInlier(const Result& result, std::size_t i) {
  return i < result.samples.size() && result.samples[i].used && !result.samples[i].outlier;
}

Spreads measureSpreads(const Result& result, const std::vector<Sample>& samples) {
  std::vector<const geometry::Transform*> inliers;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (isInlier(result, i)) inliers.push_back(&samples[i].base_T_flange);
  }
  Spreads spreads;
  if (inliers.empty()) return spreads;
  double z_min = std::numeric_limits<double>::infinity();
  double z_max = -z_min;
  double z_sum = 0;
  for (const geometry::Transform* base_T_flange : inliers) {
    const geometry::Transform camera_T_target = chainCameraTTarget(
        result.mount, *base_T_flange, result.robot_T_camera, result.robot_T_target);
    const double z = camera_T_target.translation().z();
    z_min = std::min(z_min, z);
    z_max = std::max(z_max, z);
    z_sum += z;
  }
  const double z_mean = z_sum / static_cast<double>(inliers.size());
  if (z_mean > 0) spreads.depth_ratio = (z_max - z_min) / z_mean;
  for (std::size_t i = 0; i < inliers.size(); ++i) {
    for (std::size_t j = i + 1; j < inliers.size(); ++j) {
      spreads.rotation_deg =
          std::max(spreads.rotation_deg, geometry::rotationAngleDeg(*inliers[i], *inliers[j]));
    }
  }
  return spreads;
}

// Steps 1 to 3 of the decision (header): the solve itself.
bool judgeStatus(const Result& result, const VerdictLimits& limits, Judgement* j) {
  const std::string detail = result.message.empty() ? "" : ": " + result.message;
  switch (result.status) {
    case Status::kSuccess:
      return false;
    case Status::kTooFewSamples:
      j->verdict = Verdict::kTooFewSamples;
      j->reason = "the solver had too few usable samples" + detail +
                  "; the verdict needs at least " + std::to_string(limits.min_samples) + " inliers";
      return true;
    case Status::kDegenerateMotion:
      j->verdict = Verdict::kInsufficientRotation;
      j->reason = "the rotations do not turn about two different axes" + detail;
      return true;
    default:
      j->verdict = Verdict::kFailed;
      j->reason =
          "the calibration failed (" + std::string(statusName(result.status)) + ")" + detail;
      return true;
  }
}

// Steps 4 to 9: the quality of a successful solve.
void judgeQuality(const VerdictLimits& limits, Judgement* j) {
  const int detected = j->used + j->outliers;
  const int bad = j->outliers + j->unflagged_outliers;
  if (j->used < limits.min_samples) {
    j->verdict = Verdict::kTooFewSamples;
    j->reason = std::to_string(j->used) + " samples used, at least " +
                std::to_string(limits.min_samples) + " needed";
  } else if (j->rms_px > limits.max_rms_px) {
    j->verdict = Verdict::kPoorDetection;
    j->reason = "reprojection RMS " + num(j->rms_px) + " px, above the limit of " +
                num(limits.max_rms_px) + " px";
  } else if (bad > limits.max_outlier_fraction * detected) {
    j->verdict = Verdict::kTooManyOutliers;
    j->reason = std::to_string(bad) + " of " + std::to_string(detected) +
                " samples are outliers (" + percent(static_cast<double>(bad) / detected) +
                "), above the limit of " + percent(limits.max_outlier_fraction);
    if (j->unflagged_outliers > 0) {
      j->reason += "; " + std::to_string(j->unflagged_outliers) + " of them are inliers of the " +
                   "solver with a pose error beyond " + num(limits.outlier_sigma) + " sigma";
    }
  } else if (j->rotation_spread_deg < limits.min_rotation_spread_deg) {
    j->verdict = Verdict::kInsufficientRotation;
    j->reason = "the largest rotation between two poses is " + num(j->rotation_spread_deg) +
                " deg, below the limit of " + num(limits.min_rotation_spread_deg) + " deg";
  } else if (j->depth_spread_ratio < limits.min_depth_spread_ratio) {
    j->verdict = Verdict::kInsufficientDepthSpread;
    j->reason = "the camera distance of the board spreads over " + percent(j->depth_spread_ratio) +
                " of its mean, below the limit of " + percent(limits.min_depth_spread_ratio);
  } else {
    j->verdict = Verdict::kOk;
    j->reason = std::to_string(j->used) + " samples, " + std::to_string(j->outliers) +
                " outliers, RMS " + num(j->rms_px) + " px, rotation spread " +
                num(j->rotation_spread_deg) + " deg, depth spread " +
                percent(j->depth_spread_ratio) + ", predicted pick error " +
                num(j->predicted_error_mm) + " mm (1 sigma)";
  }
}

}  // namespace

std::string_view verdictName(Verdict verdict) {
  switch (verdict) {
    case Verdict::kOk:
      return "ok";
    case Verdict::kTooFewSamples:
      return "too_few_samples";
    case Verdict::kInsufficientRotation:
      return "insufficient_rotation";
    case Verdict::kInsufficientDepthSpread:
      return "insufficient_depth_spread";
    case Verdict::kTooManyOutliers:
      return "too_many_outliers";
    case Verdict::kPoorDetection:
      return "poor_detection";
    case Verdict::kFailed:
      return "failed";
  }
  return "unknown";
}

std::string_view verdictAdvice(Verdict verdict) {
  switch (verdict) {
    case Verdict::kOk:
      return "The calibration can be used. Check it on 10 or more further poses before production.";
    case Verdict::kTooFewSamples:
      return "Too few poses were usable. Record more poses (20 or more) with the whole board in "
             "the image.";
    case Verdict::kInsufficientRotation:
      return "The poses do not turn the board enough. Tilt it about two different axes by 20 to 40 "
             "degrees between poses, and turn it about its normal.";
    case Verdict::kInsufficientDepthSpread:
      return "The poses are all at nearly the same distance from the camera. Spread them along the "
             "camera's viewing direction, over at least a tenth of the distance.";
    case Verdict::kTooManyOutliers:
      return "Many recorded robot poses do not match their images. Check that the board is fixed "
             "firmly and that each image is taken at standstill with the pose reported then.";
    case Verdict::kPoorDetection:
      return "The board is not seen sharply. Check the light (no glare or shadows on the board), "
             "the focus and exposure, and that the board is flat and clean.";
    case Verdict::kFailed:
      return "The calibration produced no result. Check the board and camera files and the pose "
             "format, then record the poses again.";
  }
  return "";
}

std::vector<Verdict> allVerdicts() {
  return {Verdict::kOk,
          Verdict::kTooFewSamples,
          Verdict::kInsufficientRotation,
          Verdict::kInsufficientDepthSpread,
          Verdict::kTooManyOutliers,
          Verdict::kPoorDetection,
          Verdict::kFailed};
}

double predictedPickErrorMm(const LabelledCovariance& base_T_camera_covariance,
                            const geometry::Transform& base_T_camera,
                            const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max) {
  if (!base_T_camera_covariance.available) return 0;
  const Matrix6 covariance = rebuiltCovariance(base_T_camera_covariance);
  const Eigen::Vector3d camera_origin = base_T_camera.translation();
  double worst = pointSigma(covariance, 0.5 * (box_min + box_max) - camera_origin);
  for (int corner = 0; corner < 8; ++corner) {
    Eigen::Vector3d p;
    for (int axis = 0; axis < 3; ++axis) {
      p(axis) = (corner >> axis) & 1 ? box_max(axis) : box_min(axis);
    }
    worst = std::max(worst, pointSigma(covariance, p - camera_origin));
  }
  return worst;
}

Judgement judge(const Result& result, const std::vector<Sample>& samples,
                const VerdictLimits& limits, const Eigen::Vector3d& box_min,
                const Eigen::Vector3d& box_max) {
  Judgement j;
  j.rms_px = result.rms_px;
  j.used = result.samples_used;
  j.outliers = result.outliers;
  const LabelledCovariance& covariance = result.camera_covariance;
  if (covariance.available) {
    j.sigma_mm = covariance.sigma.head<3>().maxCoeff();
    j.sigma_deg = covariance.sigma.tail<3>().maxCoeff();
    j.predicted_error_mm =
        result.mount == Mount::kEyeInHand
            ? j.sigma_mm
            : predictedPickErrorMm(covariance, result.robot_T_camera, box_min, box_max);
  }
  if (judgeStatus(result, limits, &j)) return j;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (isInlier(result, i) && result.samples[i].pose_error_sigma > limits.outlier_sigma) {
      ++j.unflagged_outliers;
    }
  }
  const Spreads spreads = measureSpreads(result, samples);
  j.depth_spread_ratio = spreads.depth_ratio;
  j.rotation_spread_deg = spreads.rotation_deg;
  judgeQuality(limits, &j);
  return j;
}

}  // namespace pickcell::calibration
