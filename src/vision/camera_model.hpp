// The pinhole camera with OpenCV's 5-coefficient lens distortion (k1, k2, p1, p2, k3).
//
// The templated functions are the single definition of the projection: the Ceres cost functions
// (autodiff), the renderer and PnP all call them, so model and data cannot drift apart.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <opencv2/core/mat.hpp>

#include <Eigen/Core>

namespace YAML {
class Node;
}

namespace pickcell::vision {

struct CameraIntrinsics {
  int width = 0;   ///< image width, pixels
  int height = 0;  ///< image height, pixels
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  ///< k1, k2, p1, p2, k3 (OpenCV order)
  /// True when the values come from a calibration; false for nominal (datasheet) values.
  bool calibrated = false;

  /// The 9 parameters in the order the templated functions take: fx fy cx cy k1 k2 p1 p2 k3.
  std::array<double, 9> parameters() const;
  static CameraIntrinsics fromParameters(const std::array<double, 9>& p, int width, int height,
                                         bool calibrated);
  cv::Mat cameraMatrix() const;  ///< 3x3 CV_64F
  cv::Mat distCoeffs() const;    ///< 1x5 CV_64F
};

constexpr int kIntrinsicParameterCount = 9;

/// Applies the lens distortion to normalised image coordinates (x/z, y/z).
template <typename T>
void distortNormalised(const T* intrinsics, const T& x, const T& y, T* xd, T* yd) {
  const T& k1 = intrinsics[4];
  const T& k2 = intrinsics[5];
  const T& p1 = intrinsics[6];
  const T& p2 = intrinsics[7];
  const T& k3 = intrinsics[8];
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
  *xd = x * radial + T(2) * p1 * x * y + p2 * (r2 + T(2) * x * x);
  *yd = y * radial + p1 * (r2 + T(2) * y * y) + T(2) * p2 * x * y;
}

/// Projects a point given in camera coordinates (any length unit) to pixel coordinates.
/// `intrinsics` holds fx fy cx cy k1 k2 p1 p2 k3.
template <typename T>
void projectPoint(const T* intrinsics, const T* point_camera, T* pixel) {
  const T x = point_camera[0] / point_camera[2];
  const T y = point_camera[1] / point_camera[2];
  T xd;
  T yd;
  distortNormalised(intrinsics, x, y, &xd, &yd);
  pixel[0] = intrinsics[0] * xd + intrinsics[2];
  pixel[1] = intrinsics[1] * yd + intrinsics[3];
}

/// A circle's image is an ellipse whose centre is not the image of the circle's centre: under
/// perspective the nearer half looks larger. The ellipse centre is the image of the board point
/// centre + (dx, dy) (board axes, same unit as the radius), with (dx, dy) = -radius^2 / depth *
/// (r20, r21): the pole of the line at infinity of the imaged conic, where r20, r21 are the
/// camera-frame z components of the board's x and y axes and depth is the centre's z in the
/// camera. About 0.03 mm (0.05 px) for a 12 mm circle at 1 m tilted 30 degrees, which is 5 times
/// a good detector's noise and, uncorrected, biases every hand-eye solve. Lens distortion is
/// near-affine over a small circle and affine maps keep ellipse centres, so projecting the
/// shifted point through the full model gives the distorted image's centre; its curvature is
/// left out (an estimate: a few thousandths of a pixel for 12 mm circles at 1 m, k1 -0.1).
template <typename T>
void circleImageCentreShift(const T& r20, const T& r21, const T& depth, double radius_sq, T* dx,
                            T* dy) {
  const T scale = -radius_sq / depth;
  *dx = scale * r20;
  *dy = scale * r21;
}

/// Non-template conveniences.
Eigen::Vector2d project(const CameraIntrinsics& camera, const Eigen::Vector3d& point_camera);
/// Inverts the distortion: the normalised coordinates (x/z, y/z) whose projection is `pixel`.
/// Iterative (Gauss-Newton on the forward model); exact to ~1e-10 for sane lenses.
Eigen::Vector2d undistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

/// Parses camera.yaml keys (width, height, fx, fy, cx, cy, distortion, calibrated) from a mapping;
/// also the calibration file's `camera:` and a config's `camera`. `file` and `key_prefix` feed
/// messages. Throws pickcell::InputError naming the key.
CameraIntrinsics parseCamera(const YAML::Node& node, const std::string& file,
                             const std::string& key_prefix);

/// Reads a camera.yaml file. Throws pickcell::InputError.
CameraIntrinsics loadCameraFile(const std::filesystem::path& path);

}  // namespace pickcell::vision
