#include "vision/pnp.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "vision/pnp_internal.hpp"

namespace pickcell::vision {
namespace {

// Pixel residual of one point for a pose given as angle-axis (3) and translation in mm (3).
// A circle's residual compares the detected centre with its image's centre
// (circleImageCentreShift), which perspective moves off the projected centre.
struct ReprojectionResidual {
  ReprojectionResidual(const std::array<double, 9>& intrinsics, const Eigen::Vector3d& object,
                       const Eigen::Vector2d& observed, double circle_radius_mm)
      : intrinsics_(intrinsics),
        object_(object),
        observed_(observed),
        radius_sq_(circle_radius_mm * circle_radius_mm) {}

  template <typename T>
  bool operator()(const T* const rotation, const T* const translation, T* residual) const {
    T r[9];  // row-major camera_R_target
    ceres::AngleAxisToRotationMatrix(rotation, ceres::RowMajorAdapter3x3(r));
    T camera[3];
    for (int k = 0; k < 3; ++k) {
      camera[k] = r[3 * k] * object_.x() + r[3 * k + 1] * object_.y() +
                  r[3 * k + 2] * object_.z() + translation[k];
    }
    if (radius_sq_ > 0) {
      T dx, dy;
      circleImageCentreShift(r[6], r[7], camera[2], radius_sq_, &dx, &dy);
      for (int k = 0; k < 3; ++k) camera[k] += r[3 * k] * dx + r[3 * k + 1] * dy;
    }
    std::array<T, 9> intrinsics;
    for (std::size_t k = 0; k < 9; ++k) intrinsics[k] = T(intrinsics_[k]);
    T pixel[2];
    projectPoint(intrinsics.data(), camera, pixel);
    residual[0] = pixel[0] - T(observed_.x());
    residual[1] = pixel[1] - T(observed_.y());
    return true;
  }

  std::array<double, 9> intrinsics_;
  Eigen::Vector3d object_;
  Eigen::Vector2d observed_;
  double radius_sq_;  ///< mm^2; 0: point features
};

struct Correspondences {
  std::vector<Eigen::Vector3d> object;
  std::vector<Eigen::Vector2d> pixel;
  std::vector<Eigen::Vector2d> normalised;
};

// RMS pixel error of a pose (of the circles' image centres when circle_radius_mm > 0); infinity
// when a point is behind the camera.
double reprojectionRms(const CameraIntrinsics& camera, const Correspondences& c,
                       const geometry::Transform& camera_T_target, double circle_radius_mm) {
  double sum = 0;
  const Eigen::Matrix3d& r = camera_T_target.linear();
  for (std::size_t k = 0; k < c.object.size(); ++k) {
    Eigen::Vector3d p = camera_T_target * c.object[k];
    if (!(p.z() > 0)) return std::numeric_limits<double>::infinity();
    if (circle_radius_mm > 0) {
      double dx = 0, dy = 0;
      circleImageCentreShift(r(2, 0), r(2, 1), p.z(), circle_radius_mm * circle_radius_mm, &dx,
                             &dy);
      p += r.col(0) * dx + r.col(1) * dy;
    }
    sum += (project(camera, p) - c.pixel[k]).squaredNorm();
  }
  const double rms = std::sqrt(sum / static_cast<double>(c.object.size()));
  return std::isfinite(rms) ? rms : std::numeric_limits<double>::infinity();
}

// Eigenvalues (ascending) of the points' scatter matrix: their spread along the principal axes.
Eigen::Vector3d spread(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
}

bool coplanar(const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Vector3d ev = spread(points);
  return ev(0) <= 1e-9 * ev(2);
}

bool collinear(const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Vector3d ev = spread(points);
  return ev(1) <= 1e-9 * ev(2);
}

geometry::Transform fromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  geometry::Matrix3 rotation;
  geometry::Vector3 translation;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rotation(i, j) = r.at<double>(i, j);
    translation(i) = tvec.at<double>(i);
  }
  return geometry::makeTransform(rotation, translation);
}

// OpenCV's starting poses on the undistorted normalised points (identity camera matrix). IPPE
// returns both solutions of the planar ambiguity; the caller picks by reprojection error.
std::vector<geometry::Transform> opencvPoses(const Correspondences& c) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (std::size_t k = 0; k < c.object.size(); ++k) {
    object.emplace_back(c.object[k].x(), c.object[k].y(), c.object[k].z());
    image.emplace_back(c.normalised[k].x(), c.normalised[k].y());
  }
  const cv::Mat k_identity = cv::Mat::eye(3, 3, CV_64F);
  std::vector<geometry::Transform> poses;
  const int method = coplanar(c.object) ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_SQPNP;
  try {
    std::vector<cv::Mat> rvecs;
    std::vector<cv::Mat> tvecs;
    cv::solvePnPGeneric(object, image, k_identity, cv::noArray(), rvecs, tvecs, false,
                        static_cast<cv::SolvePnPMethod>(method));
    for (std::size_t k = 0; k < rvecs.size(); ++k) {
      poses.push_back(fromRvecTvec(rvecs[k], tvecs[k]));
    }
  } catch (const cv::Exception&) {
    // Degenerate input for OpenCV; ViSP's start may still work.
  }
  return poses;
}

// Why the detection cannot be used at all (empty when it can).
std::string detectionFailure(const CameraIntrinsics& camera, const Detection& detection) {
  if (!detection.found) return "no detection: " + detection.failure;
  if (detection.image_points.size() != detection.object_indices.size()) {
    return "detection has " + std::to_string(detection.image_points.size()) + " image points but " +
           std::to_string(detection.object_indices.size()) + " object indices";
  }
  if (!(camera.fx > 0) || !(camera.fy > 0)) return "camera focal length must be > 0";
  return {};
}

// Pairs each image point with its object point and its undistorted normalised coordinates.
// Returns the failure (empty on success).
std::string pairPoints(const CameraIntrinsics& camera,
                       const std::vector<Eigen::Vector3d>& object_points,
                       const Detection& detection, Correspondences* c) {
  for (std::size_t k = 0; k < detection.image_points.size(); ++k) {
    const int index = detection.object_indices[k];
    if (index < 0 || static_cast<std::size_t>(index) >= object_points.size()) {
      return "object index " + std::to_string(index) + " out of range (target has " +
             std::to_string(object_points.size()) + " points)";
    }
    const Eigen::Vector2d& pixel = detection.image_points[k];
    const Eigen::Vector2d xy = undistortPixel(camera, pixel);
    if (!pixel.allFinite() || !xy.allFinite()) {
      return "image point " + std::to_string(k) + " is not finite";
    }
    c->object.push_back(object_points[static_cast<std::size_t>(index)]);
    c->pixel.push_back(pixel);
    c->normalised.push_back(xy);
  }
  if (c->object.size() < 4) {
    return "too few points for PnP: " + std::to_string(c->object.size()) + " (need at least 4)";
  }
  if (collinear(c->object)) {
    return "object points are collinear: the pose about their line is undetermined";
  }
  return {};
}

struct ScoredPose {
  geometry::Transform pose;
  double rms_px = 0;
};

// Starting pose: the best of OpenCV's and ViSP's by pixel error through the full model; nullopt
// when none puts the points in front of the camera.
std::optional<ScoredPose> bestStart(const CameraIntrinsics& camera, const Correspondences& c,
                                    double circle_radius_mm) {
  std::vector<geometry::Transform> starts = opencvPoses(c);
  if (auto visp = internal::vispPose(c.object, c.normalised)) starts.push_back(*visp);
  std::optional<ScoredPose> best;
  double best_rms = std::numeric_limits<double>::infinity();
  for (const auto& pose : starts) {
    const double rms = reprojectionRms(camera, c, pose, circle_radius_mm);
    if (rms < best_rms) {
      best_rms = rms;
      best = ScoredPose{pose, rms};
    }
  }
  return best;
}

ceres::Solver::Options refinementOptions() {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  options.gradient_tolerance = 1e-16;
  options.num_threads = 1;
  return options;
}

// Least-squares refinement of `start` on the pixel residuals through the full distortion model
// (the starts only saw undistorted points). Returns `start` when the solve is unusable.
geometry::Transform refinePose(const CameraIntrinsics& camera, const Correspondences& c,
                               const geometry::Transform& start, double circle_radius_mm) {
  const Eigen::Vector3d start_rotation = geometry::rotationVector(start.rotation());
  std::array<double, 3> rotation = {start_rotation.x(), start_rotation.y(), start_rotation.z()};
  std::array<double, 3> translation = {start.translation().x(), start.translation().y(),
                                       start.translation().z()};
  const auto intrinsics = camera.parameters();
  ceres::Problem problem;
  for (std::size_t k = 0; k < c.object.size(); ++k) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3, 3>(
                                 new ReprojectionResidual(intrinsics, c.object[k], c.pixel[k],
                                                          circle_radius_mm)),
                             nullptr, rotation.data(), translation.data());
  }
  ceres::Solver::Summary summary;
  ceres::Solve(refinementOptions(), &problem, &summary);
  if (!summary.IsSolutionUsable()) return start;
  return geometry::makeTransform(
      geometry::fromRotationVector(Eigen::Vector3d(rotation[0], rotation[1], rotation[2])),
      Eigen::Vector3d(translation[0], translation[1], translation[2]));
}

}  // namespace

double featureRadiusMm(const TargetSpec& target) {
  const bool circles = target.type == TargetType::kCirclesAsymmetric ||
                       target.type == TargetType::kCirclesSymmetric;
  return circles && std::isfinite(target.diameter_mm) && target.diameter_mm > 0
             ? target.diameter_mm / 2.0
             : 0.0;
}

PnpResult estimatePose(const CameraIntrinsics& camera,
                       const std::vector<Eigen::Vector3d>& object_points,
                       const Detection& detection, double circle_radius_mm) {
  PnpResult result;
  result.failure = detectionFailure(camera, detection);
  Correspondences c;
  if (result.failure.empty()) result.failure = pairPoints(camera, object_points, detection, &c);
  if (!result.failure.empty()) return result;
  const std::optional<ScoredPose> start = bestStart(camera, c, circle_radius_mm);
  if (!start) {
    result.failure =
        "no initial pose: the points are degenerate (collinear or repeated?) or "
        "the target would be behind the camera";
    return result;
  }
  const geometry::Transform refined = refinePose(camera, c, start->pose, circle_radius_mm);
  const double refined_rms = reprojectionRms(camera, c, refined, circle_radius_mm);
  // Keep the better of start and refinement (a failed solve must not make things worse).
  if (refined_rms <= start->rms_px) {
    result.camera_T_target = refined;
    result.rms_px = refined_rms;
  } else {
    result.camera_T_target = start->pose;
    result.rms_px = start->rms_px;
  }
  if (!std::isfinite(result.rms_px)) {
    result.failure = "pose puts target points behind the camera";
    return result;
  }
  result.ok = true;
  return result;
}

}  // namespace pickcell::vision
