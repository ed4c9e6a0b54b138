// walkingOrder() and suggestOrder(): in which order to visit planned poses.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "calibration/pose_plan.hpp"

namespace pickcell::calibration {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::Transform;

constexpr double kWalkMmPerDeg = 5.0;
constexpr double kRotationScaleDeg = 20.0;
constexpr double kMinDepthScaleMm = 50.0;
constexpr double kGoodDepthSpread = 0.30;  // of the mean depth; below it the summary warns

std::string rounded(double v) {
  return std::to_string(std::lround(v));
}

// A pose as suggestOrder compares poses: the board centre's depth and the flange rotation.
struct Probe {
  double depth_mm = 0;
  Matrix3d base_R_flange = Matrix3d::Identity();
};

// How the distance weighs depth against rotation, and which part of a rotation counts.
struct Metric {
  double w_depth = 1;
  double w_rot = 1;
  double depth_scale_mm = kMinDepthScaleMm;
  bool perpendicular_only = false;
  Vector3d axis = Vector3d::UnitZ();  // base frame; with perpendicular_only
};

// The board centre in the target frame (on the board, z = 0) from the candidates: depth_mm is
// the z of camera_T_target * centre. Least squares; with every board facing the camera squarely
// the centre does not change the depth and the origin serves.
Vector3d boardCentre(const std::vector<PlannedPose>& candidates) {
  Eigen::Matrix2d normal = Eigen::Matrix2d::Zero();
  Vector2d rhs = Vector2d::Zero();
  for (const PlannedPose& c : candidates) {
    const Vector2d a(c.camera_T_target.linear()(2, 0), c.camera_T_target.linear()(2, 1));
    normal += a * a.transpose();
    rhs += a * (c.depth_mm - c.camera_T_target.translation().z());
  }
  if (Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(normal).eigenvalues()(0) < 1e-6) {
    return Vector3d::Zero();
  }
  const Vector2d centre = normal.ldlt().solve(rhs);
  return {centre.x(), centre.y(), 0.0};
}

// From the covariance's largest axis (rotations scaled to mm at the mean depth, the lever arm of
// an angle error): what the next poses must add. See pose_plan.hpp.
Metric metricFor(const std::optional<LabelledCovariance>& covariance,
                 const Transform& base_T_camera, double mean_depth_mm, double depth_scale_mm) {
  Metric metric;
  metric.depth_scale_mm = depth_scale_mm;
  if (!covariance || !covariance->available) return metric;
  Eigen::Matrix<double, 6, 1> sigma = covariance->sigma;
  sigma.tail<3>() *= geometry::degToRad(1.0) * mean_depth_mm;
  const Eigen::Matrix<double, 6, 6> c =
      sigma.asDiagonal() * covariance->correlation * sigma.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(c);
  const Eigen::Matrix<double, 6, 1> v = eigen.eigenvectors().col(5);
  if (!v.allFinite() || !(eigen.eigenvalues()(5) > 0)) return metric;
  metric.perpendicular_only = true;
  if (v.head<3>().squaredNorm() >= v.tail<3>().squaredNorm()) {
    metric.axis = v.head<3>().normalized();
    const double along = metric.axis.dot(base_T_camera.linear().col(2));
    metric.w_depth = along * along;
    metric.w_rot = 1.0 - metric.w_depth;
  } else {
    metric.axis = v.tail<3>().normalized();
    metric.w_depth = 0;
    metric.w_rot = 1;
  }
  return metric;
}

double distanceSquared(const Metric& m, const Probe& a, const Probe& b) {
  const double dz = (a.depth_mm - b.depth_mm) / m.depth_scale_mm;
  Vector3d w = geometry::rotationVector(a.base_R_flange * b.base_R_flange.transpose());
  if (m.perpendicular_only) w -= w.dot(m.axis) * m.axis;
  const double dr = geometry::radToDeg(w.norm()) / kRotationScaleDeg;
  return m.w_depth * dz * dz + m.w_rot * dr * dr;
}

// The candidate that faces the camera most squarely, ties to the one nearest the mean depth.
std::size_t squarestCandidate(const std::vector<PlannedPose>& candidates, double mean_depth_mm) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < candidates.size(); ++i) {
    const auto key = [&](std::size_t k) {
      return std::pair{std::round(candidates[k].tilt_deg * 10),
                       std::abs(candidates[k].depth_mm - mean_depth_mm)};
    };
    if (key(i) < key(best)) best = i;
  }
  return best;
}

}  // namespace

std::string planSummary(const std::vector<PlannedPose>& poses) {
  if (poses.empty()) return "0 poses";
  const auto range = [&](auto field) {
    const auto [lo, hi] = std::minmax_element(
        poses.begin(), poses.end(), [&](auto& a, auto& b) { return field(a) < field(b); });
    return rounded(field(*lo)) + ".." + rounded(field(*hi));
  };
  double lo = poses[0].depth_mm;
  double hi = lo;
  double mean = 0;
  for (const auto& p : poses) {
    lo = std::min(lo, p.depth_mm);
    hi = std::max(hi, p.depth_mm);
    mean += p.depth_mm / static_cast<double>(poses.size());
  }
  const double spread = (hi - lo) / mean;
  std::string s = std::to_string(poses.size()) + " poses, depth " + rounded(lo) + ".." +
                  rounded(hi) + " mm (spread " + rounded(100 * spread) + " % of the mean " +
                  rounded(mean) + " mm), tilt " +
                  range([](const PlannedPose& p) { return p.tilt_deg; }) + " deg, turn " +
                  range([](const PlannedPose& p) { return p.turn_deg; }) + " deg";
  if (spread < kGoodDepthSpread) {
    s += "; warning: depth spread under " + rounded(100 * kGoodDepthSpread) +
         " % of the mean, the camera's depth will be weakly determined";
  }
  return s;
}

std::vector<std::size_t> walkingOrder(const std::vector<PlannedPose>& poses,
                                      const Eigen::Vector3d& start_base) {
  std::vector<std::size_t> order;
  std::vector<bool> visited(poses.size(), false);
  const PlannedPose* at = nullptr;
  while (order.size() < poses.size()) {
    std::size_t best = poses.size();
    double best_cost = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < poses.size(); ++i) {
      if (visited[i]) continue;
      const Transform& next = poses[i].base_T_flange;
      const double cost =
          at ? geometry::translationDistance(at->base_T_flange, next) +
                   kWalkMmPerDeg * geometry::rotationAngleDeg(at->base_T_flange, next)
             : (next.translation() - start_base).norm();
      if (cost < best_cost) {
        best = i;
        best_cost = cost;
      }
    }
    visited[best] = true;
    order.push_back(best);
    at = &poses[best];
  }
  return order;
}

std::vector<std::size_t> suggestOrder(
    const std::vector<PlannedPose>& candidates,
    const std::vector<geometry::Transform>& captured_base_T_flange,
    const geometry::Transform& base_T_camera,
    const std::optional<LabelledCovariance>& base_T_camera_covariance) {
  if (candidates.empty()) return {};
  // Every candidate carries the plan's flange_T_target; captured poses are measured through it.
  const Transform flange_T_target =
      candidates[0].base_T_flange.inverse() * base_T_camera * candidates[0].camera_T_target;
  const Vector3d centre = boardCentre(candidates);
  const Transform camera_T_base = base_T_camera.inverse();
  const auto probe = [&](const Transform& base_T_flange) {
    return Probe{(camera_T_base * base_T_flange * flange_T_target * centre).z(),
                 base_T_flange.linear()};
  };
  std::vector<Probe> cand;
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double mean = 0;
  for (const PlannedPose& c : candidates) {
    cand.push_back(probe(c.base_T_flange));
    lo = std::min(lo, cand.back().depth_mm);
    hi = std::max(hi, cand.back().depth_mm);
    mean += cand.back().depth_mm / static_cast<double>(candidates.size());
  }
  const Metric metric = metricFor(base_T_camera_covariance, base_T_camera, mean,
                                  std::max(kMinDepthScaleMm, 0.25 * (hi - lo)));

  // nearest[i]: squared distance of candidate i to the nearest captured or taken pose.
  std::vector<double> nearest(cand.size(), std::numeric_limits<double>::infinity());
  const auto take = [&](const Probe& p) {
    for (std::size_t i = 0; i < cand.size(); ++i) {
      nearest[i] = std::min(nearest[i], distanceSquared(metric, cand[i], p));
    }
  };
  for (const Transform& t : captured_base_T_flange) take(probe(t));
  std::vector<std::size_t> order;
  std::vector<bool> used(cand.size(), false);
  if (captured_base_T_flange.empty()) order.push_back(squarestCandidate(candidates, mean));
  while (order.size() < cand.size()) {
    if (!order.empty() && !used[order.back()]) {
      used[order.back()] = true;
      take(cand[order.back()]);
      continue;
    }
    std::size_t best = cand.size();
    for (std::size_t i = 0; i < cand.size(); ++i) {
      if (!used[i] && (best == cand.size() || nearest[i] > nearest[best])) best = i;
    }
    order.push_back(best);
  }
  return order;
}

}  // namespace pickcell::calibration
