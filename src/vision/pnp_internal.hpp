// Pieces of PnP kept apart from pnp.cpp. Not part of the public contract.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "geometry/transform.hpp"

namespace pickcell::vision::internal {

/// camera_T_object from undistorted normalised image points (x/z, y/z) by ViSP's vpPose
/// (Dementhon or Lagrange, whichever has the lower residual, then ViSP's virtual visual
/// servoing). nullopt when ViSP fails. Implemented in pnp_visp.cpp (C++17 for ViSP's headers).
std::optional<geometry::Transform> vispPose(const std::vector<Eigen::Vector3d>& object_points,
                                            const std::vector<Eigen::Vector2d>& normalised);

}  // namespace pickcell::vision::internal
