// The cameras and boards the test suites image, in one place. The presets differ on purpose
// (a full-HD industrial lens, a small webcam-like lens, a strongly distorted wide lens), so each
// test picks the one whose condition it exercises; makeCamera/makeGrid build any other.
#pragma once

#include <array>

#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::testing {

/// Intrinsics in pixels; `distortion` is k1, k2, p1, p2, k3 (OpenCV order).
inline vision::CameraIntrinsics makeCamera(int width, int height, double fx, double fy, double cx,
                                           double cy, std::array<double, 5> distortion = {},
                                           bool calibrated = false) {
  vision::CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = fx;
  c.fy = fy;
  c.cx = cx;
  c.cy = cy;
  c.distortion = distortion;
  c.calibrated = calibrated;
  return c;
}

/// A circle grid or chessboard: rows x cols features, spacing and circle diameter in mm.
inline vision::TargetSpec makeGrid(vision::TargetType type, int rows, int cols, double spacing_mm,
                                   double diameter_mm = 0) {
  vision::TargetSpec t;
  t.type = type;
  t.rows = rows;
  t.cols = cols;
  t.spacing_mm = spacing_mm;
  t.diameter_mm = diameter_mm;
  return t;
}

/// 1920x1200 industrial camera, moderate barrel distortion (k1 -0.12), off-centre.
inline vision::CameraIntrinsics fullHdCamera(double k3 = 0.0) {
  return makeCamera(1920, 1200, 2400.0, 2398.0, 963.5, 597.2, {-0.12, 0.09, 4e-4, -3e-4, k3});
}

/// 640x480 small camera (k1 -0.15).
inline vision::CameraIntrinsics smallCamera() {
  return makeCamera(640, 480, 800.0, 800.0, 321.0, 238.5, {-0.15, 0.05, 0.0, 0.0, 0.0});
}

/// 800x600 wide lens with strong barrel distortion (k1 -0.25) and tangential terms.
inline vision::CameraIntrinsics strongBarrelCamera() {
  return makeCamera(800, 600, 905.0, 901.5, 412.3, 289.6, {-0.25, 0.12, 1.2e-3, -8e-4, 0.0});
}

/// The asymmetric circle grid most tests use: 11 x 4, 20 mm pitch, 12 mm circles.
inline vision::TargetSpec asymmetricGrid() {
  return makeGrid(vision::TargetType::kCirclesAsymmetric, 11, 4, 20.0, 12.0);
}

}  // namespace pickcell::testing
