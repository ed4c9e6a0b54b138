#include "vision/camera_model.hpp"

#include <Eigen/Dense>

namespace pickcell::vision {

std::array<double, 9> CameraIntrinsics::parameters() const {
  return {fx,           fy, cx, cy, distortion[0], distortion[1], distortion[2], distortion[3],
          distortion[4]};
}

CameraIntrinsics CameraIntrinsics::fromParameters(const std::array<double, 9>& p, int width,
                                                  int height, bool calibrated) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = p[0];
  c.fy = p[1];
  c.cx = p[2];
  c.cy = p[3];
  c.distortion = {p[4], p[5], p[6], p[7], p[8]};
  c.calibrated = calibrated;
  return c;
}

cv::Mat CameraIntrinsics::cameraMatrix() const {
  cv::Mat k = cv::Mat::eye(3, 3, CV_64F);
  k.at<double>(0, 0) = fx;
  k.at<double>(1, 1) = fy;
  k.at<double>(0, 2) = cx;
  k.at<double>(1, 2) = cy;
  return k;
}

cv::Mat CameraIntrinsics::distCoeffs() const {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = distortion[static_cast<std::size_t>(i)];
  return d;
}

Eigen::Vector2d project(const CameraIntrinsics& camera, const Eigen::Vector3d& point_camera) {
  const auto p = camera.parameters();
  Eigen::Vector2d pixel;
  projectPoint(p.data(), point_camera.data(), pixel.data());
  return pixel;
}

Eigen::Vector2d undistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const auto p = camera.parameters();
  const Eigen::Vector2d target((pixel.x() - camera.cx) / camera.fx,
                               (pixel.y() - camera.cy) / camera.fy);
  Eigen::Vector2d xy = target;
  for (int iteration = 0; iteration < 20; ++iteration) {
    double xd = 0;
    double yd = 0;
    distortNormalised(p.data(), xy.x(), xy.y(), &xd, &yd);
    const Eigen::Vector2d residual(xd - target.x(), yd - target.y());
    if (residual.norm() < 1e-14) break;
    // Numerical Jacobian of the distortion; 2x2 and well conditioned for real lenses.
    constexpr double h = 1e-7;
    Eigen::Matrix2d jacobian;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d shifted = xy;
      shifted[k] += h;
      double sx = 0;
      double sy = 0;
      distortNormalised(p.data(), shifted.x(), shifted.y(), &sx, &sy);
      jacobian(0, k) = (sx - xd) / h;
      jacobian(1, k) = (sy - yd) / h;
    }
    xy -= jacobian.partialPivLu().solve(residual);
  }
  return xy;
}

}  // namespace pickcell::vision
