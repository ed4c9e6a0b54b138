// Renders a target as a camera would see it: the ground-truth image source for tests, the
// calibration benchmark and the simulated camera.
#pragma once

#include <cstdint>
#include <random>

#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {

struct RenderOptions {
  double blur_sigma_px = 0.6;   ///< Gaussian optical blur, pixels
  double noise_sigma = 2.0;     ///< additive Gaussian sensor noise, grey levels
  int supersampling = 4;        ///< samples per pixel side on feature edges (anti-aliasing)
  std::uint8_t background = 60; ///< grey level outside the board
  std::uint8_t board = 210;     ///< board surface
  std::uint8_t feature = 30;    ///< circles, dark squares, tag black cells
  double margin_mm = -1;        ///< board border around the features; < 0: one spacing (or tag size)
  bool light_on_dark = false;   ///< swap board and feature levels
};

/// Renders `target` at `camera_T_target` (mm) through the camera's full model (with distortion).
/// Returns an 8-bit single-channel image of the camera's size. Deterministic for a given `rng`.
cv::Mat renderTarget(const CameraIntrinsics& camera, const TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng);

}  // namespace pickcell::vision
