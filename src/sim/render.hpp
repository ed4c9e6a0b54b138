// Renders a target as a camera would see it: the ground-truth image source for tests, the
// calibration benchmark and the simulated camera.
//
// Geometry: every image sample is mapped back through the full lens model (the inverse of
// camera_model.hpp's projection) to a ray, intersected with the board plane (z = 0 of the target
// frame) and classified as background, board or feature. Pixel (u, v) covers
// [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5] (OpenCV: pixel centres at integers); a pixel whose
// footprint lies inside one region takes that region's level, one straddling an edge is cut into
// cells whose area coverage is computed, so grey values are area coverages and a rendered circle's
// centroid is the centroid of the disk's true image (measured: within 0.002 px, with distortion and
// 30 deg tilt). ChArUco boards, whose markers this cannot draw, go through a texture instead
// (render_texture.hpp: the board drawn by OpenCV, sampled n x n times per pixel through the same
// lens model). Then optional Gaussian blur and additive Gaussian noise.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::sim {

struct RenderOptions {
  double blur_sigma_px = 0.6;  ///< Gaussian optical blur, pixels; <= 0: none
  double noise_sigma = 2.0;    ///< additive Gaussian sensor noise, grey levels; <= 0: none
  /// Anti-aliasing: an edge pixel is cut into supersampling x supersampling cells, each cut
  /// exactly along a straight edge (junction cells: 16 point samples). 1..32.
  int supersampling = 4;
  std::uint8_t background = 60;  ///< grey level outside the board
  std::uint8_t board = 210;      ///< board surface
  std::uint8_t feature = 30;     ///< circles, dark squares, tag black cells
  double margin_mm = -1;       ///< board border around the features; < 0: one spacing (or tag size)
  bool light_on_dark = false;  ///< swap board and feature levels
};

/// The board's outline in the target frame (mm, z = 0): the features' extent plus the margin.
struct BoardRectangle {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
};
/// Throws std::invalid_argument for an apriltag target or impossible dimensions.
BoardRectangle boardRectangle(const vision::TargetSpec& target, const RenderOptions& options);

/// The normalised rays (x/z, y/z) of a camera's pixel corners, computed once per camera and reused
/// for every frame (the expensive part of rendering is inverting the distortion).
class PixelRayGrid {
 public:
  /// Throws std::invalid_argument for a non-positive image size or focal length.
  explicit PixelRayGrid(const vision::CameraIntrinsics& camera);

  const vision::CameraIntrinsics& camera() const { return camera_; }

  /// Normalised coordinates of the pixel corner (u - 0.5, v - 0.5), u in [0, width],
  /// v in [0, height]; float precision, NaN where the inversion failed.
  Eigen::Vector2f corner(int u, int v) const {
    const std::size_t i =
        2 * (static_cast<std::size_t>(v) * static_cast<std::size_t>(camera_.width + 1) +
             static_cast<std::size_t>(u));
    return {corners_[i], corners_[i + 1]};
  }

  /// Exact normalised coordinates of any image position (pixels), i.e. undistortPixel(), started
  /// from the grid so that it costs one or two Newton steps. Returns false if it does not converge.
  bool ray(double u, double v, Eigen::Vector2d* xy) const;

 private:
  vision::CameraIntrinsics camera_;
  std::vector<float> corners_;  // (width + 1) * (height + 1) pairs
};

/// Renders `target` at `camera_T_target` (mm) through the camera's full model (with distortion).
/// Returns an 8-bit single-channel image of the camera's size. Deterministic for a given `rng`
/// (it draws exactly one number from it), whatever the number of threads. Throws
/// std::invalid_argument for an apriltag target (not supported) or bad options.
cv::Mat renderTarget(const PixelRayGrid& rays, const vision::TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng);

/// Same, building the ray grid for this one call (about 0.1 s more per full-HD frame).
cv::Mat renderTarget(const vision::CameraIntrinsics& camera, const vision::TargetSpec& target,
                     const geometry::Transform& camera_T_target, const RenderOptions& options,
                     std::mt19937_64& rng);

}  // namespace pickcell::sim
