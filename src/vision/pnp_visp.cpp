// ViSP's pose from points, as one of PnP's starting poses. C++17: ViSP 3.5's headers are not
// valid C++20 (see src/CMakeLists.txt).
#include <cmath>

#include <visp3/core/vpException.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpPoint.h>
#include <visp3/vision/vpPose.h>

#include "vision/pnp_internal.hpp"

namespace pickcell::vision::internal {

std::optional<geometry::Transform> vispPose(const std::vector<Eigen::Vector3d>& object_points,
                                            const std::vector<Eigen::Vector2d>& normalised) {
  if (object_points.size() != normalised.size() || object_points.size() < 4) return std::nullopt;
  vpPose pose;
  for (std::size_t k = 0; k < object_points.size(); ++k) {
    // ViSP works in any length unit as long as it is the same throughout: mm here.
    vpPoint p(object_points[k].x(), object_points[k].y(), object_points[k].z());
    p.set_x(normalised[k].x());
    p.set_y(normalised[k].y());
    pose.addPoint(p);
  }
  std::optional<geometry::Transform> best;
  double best_residual = 0;
  // Each linear method fails on some configurations; keep whichever does better.
  for (const auto method : {vpPose::DEMENTHON_VIRTUAL_VS, vpPose::LAGRANGE_VIRTUAL_VS}) {
    try {
      vpHomogeneousMatrix c_m_o;
      if (!pose.computePose(method, c_m_o)) continue;
      const double residual = pose.computeResidual(c_m_o);
      if (!std::isfinite(residual)) continue;
      if (best && residual >= best_residual) continue;
      geometry::Matrix4 m;
      for (unsigned r = 0; r < 4; ++r) {
        for (unsigned c = 0; c < 4; ++c) m(r, c) = c_m_o[r][c];
      }
      if (!m.allFinite()) continue;
      best = geometry::orthonormalised(m);
      best_residual = residual;
    } catch (const vpException&) {
      // Degenerate configuration for this method: try the other one.
    }
  }
  return best;
}

}  // namespace pickcell::vision::internal
