// Pieces of the renderer shared between its files. Not part of the public contract.
#pragma once

#include <array>

#include <ceres/jet.h>
#include <Eigen/Core>

#include "vision/camera_model.hpp"

namespace pickcell::sim::internal {

using Jet2 = ceres::Jet<double, 2>;

/// The camera's model parameters (camera_model.hpp's order) as constant jets.
std::array<Jet2, 9> jetParameters(const vision::CameraIntrinsics& camera);

/// Newton on the forward model of camera_model.hpp (its derivatives by autodiff), so the inverse
/// can never drift from the projection. `xy` is the start on entry and the solution on exit.
bool invertDistortion(const std::array<Jet2, 9>& params, double xd_target, double yd_target,
                      Eigen::Vector2d* xy);

}  // namespace pickcell::sim::internal
