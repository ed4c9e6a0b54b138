// Pieces of the renderer shared between its files. Not part of the public contract.
#pragma once

#include <array>

#include <ceres/jet.h>
#include <Eigen/Core>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::sim::internal {

using Jet2 = ceres::Jet<double, 2>;

/// The camera's model parameters (camera_model.hpp's order) as constant jets.
std::array<Jet2, 9> jetParameters(const vision::CameraIntrinsics& camera);

/// Newton on the forward model of camera_model.hpp (its derivatives by autodiff), so the inverse
/// can never drift from the projection. `xy` is the start on entry and the solution on exit.
bool invertDistortion(const std::array<Jet2, 9>& params, double xd_target, double yd_target,
                      Eigen::Vector2d* xy);

// The board plane (z = 0 of the target frame) as seen from the camera: where the ray through a
// normalised image point meets it.
class BoardPlane {
 public:
  explicit BoardPlane(const geometry::Transform& camera_T_target) {
    // Rays are cast from the camera centre in target coordinates.
    const geometry::Transform target_T_camera = camera_T_target.inverse();
    rotation_ = target_T_camera.linear();
    origin_ = target_T_camera.translation();
  }

  // False when the ray is parallel to or points away from the plane.
  bool intersect(double x, double y, double* bx, double* by) const {
    const Eigen::Vector3d d = rotation_.col(0) * x + rotation_.col(1) * y + rotation_.col(2);
    if (!(d.z() * origin_.z() < 0)) return false;
    const double s = -origin_.z() / d.z();
    *bx = origin_.x() + s * d.x();
    *by = origin_.y() + s * d.y();
    return true;
  }

 private:
  Eigen::Matrix3d rotation_;
  Eigen::Vector3d origin_;
};

}  // namespace pickcell::sim::internal
