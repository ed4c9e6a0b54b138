// The renderer's inverse lens model: pixel positions back to normalised rays.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "sim/render.hpp"
#include "sim/render_internal.hpp"

namespace pickcell::sim {

using vision::CameraIntrinsics;

namespace internal {

bool invertDistortion(const std::array<Jet2, 9>& params, double xd_target, double yd_target,
                      Eigen::Vector2d* xy) {
  double x = xy->x();
  double y = xy->y();
  for (int iteration = 0; iteration < 30; ++iteration) {
    Jet2 jx(x, 0);
    Jet2 jy(y, 1);
    Jet2 xd;
    Jet2 yd;
    vision::distortNormalised(params.data(), jx, jy, &xd, &yd);
    const double rx = xd.a - xd_target;
    const double ry = yd.a - yd_target;
    const double a = xd.v[0], b = xd.v[1], c = yd.v[0], d = yd.v[1];
    const double det = a * d - b * c;
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return false;
    const double dx = (d * rx - b * ry) / det;
    const double dy = (a * ry - c * rx) / det;
    x -= dx;
    y -= dy;
    if (!std::isfinite(x) || !std::isfinite(y)) return false;
    // Quadratic convergence: once the step is this small the remaining error is far below it.
    if (std::abs(dx) + std::abs(dy) < 1e-11) {
      *xy = {x, y};
      return true;
    }
  }
  return false;
}

std::array<Jet2, 9> jetParameters(const CameraIntrinsics& camera) {
  const auto p = camera.parameters();
  std::array<Jet2, 9> jets;
  for (std::size_t i = 0; i < 9; ++i) jets[i] = Jet2(p[i]);
  return jets;
}

}  // namespace internal

PixelRayGrid::PixelRayGrid(const CameraIntrinsics& camera) : camera_(camera) {
  if (camera.width < 1 || camera.height < 1 || !(camera.fx > 0) || !(camera.fy > 0)) {
    throw std::invalid_argument("PixelRayGrid: camera needs width, height, fx, fy > 0, got " +
                                std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                                ", fx " + std::to_string(camera.fx) + ", fy " +
                                std::to_string(camera.fy));
  }
  const int cols = camera.width + 1;
  const int rows = camera.height + 1;
  corners_.assign(2 * static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows), 0.0f);
  const auto params = internal::jetParameters(camera);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& range) {
    for (int v = range.start; v < range.end; ++v) {
      const double yd = (v - 0.5 - camera_.cy) / camera_.fy;
      bool have_previous = false;
      Eigen::Vector2d previous(0, 0);
      for (int u = 0; u < cols; ++u) {
        const double xd = (u - 0.5 - camera_.cx) / camera_.fx;
        // Along a row the solution moves smoothly: start from the neighbour's.
        Eigen::Vector2d xy = have_previous ? previous : Eigen::Vector2d(xd, yd);
        have_previous = internal::invertDistortion(params, xd, yd, &xy);
        const std::size_t i = 2 * (static_cast<std::size_t>(v) * static_cast<std::size_t>(cols) +
                                   static_cast<std::size_t>(u));
        corners_[i] = have_previous ? static_cast<float>(xy.x()) : nan;
        corners_[i + 1] = have_previous ? static_cast<float>(xy.y()) : nan;
        if (have_previous) previous = xy;
      }
    }
  });
}

bool PixelRayGrid::ray(double u, double v, Eigen::Vector2d* xy) const {
  const auto params = internal::jetParameters(camera_);
  const double xd = (u - camera_.cx) / camera_.fx;
  const double yd = (v - camera_.cy) / camera_.fy;
  // Start from the grid's bilinear interpolation when inside it, else from the pinhole guess.
  const double gu = u + 0.5;
  const double gv = v + 0.5;
  Eigen::Vector2d start(xd, yd);
  if (gu >= 0 && gv >= 0 && gu <= camera_.width && gv <= camera_.height) {
    const int u0 = std::min(static_cast<int>(gu), camera_.width - 1);
    const int v0 = std::min(static_cast<int>(gv), camera_.height - 1);
    const double a = gu - u0;
    const double b = gv - v0;
    const Eigen::Vector2d c00 = corner(u0, v0).cast<double>();
    const Eigen::Vector2d c10 = corner(u0 + 1, v0).cast<double>();
    const Eigen::Vector2d c01 = corner(u0, v0 + 1).cast<double>();
    const Eigen::Vector2d c11 = corner(u0 + 1, v0 + 1).cast<double>();
    const Eigen::Vector2d interpolated =
        (1 - b) * ((1 - a) * c00 + a * c10) + b * ((1 - a) * c01 + a * c11);
    if (interpolated.allFinite()) start = interpolated;
  }
  *xy = start;
  return internal::invertDistortion(params, xd, yd, xy);
}

}  // namespace pickcell::sim
