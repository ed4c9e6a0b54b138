// The texture path of the renderer, for boards the analytic one cannot draw (ChArUco markers):
// the board is drawn flat once at high resolution (OpenCV's CharucoBoard::draw) and every image
// sample is mapped through the full lens model (PixelRayGrid) onto the board plane, where the
// texture is sampled bilinearly. Each pixel averages supersampling x supersampling samples spread
// over its footprint, so edges are anti-aliased. Not part of the public contract: renderTarget()
// dispatches here.
#pragma once

#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "vision/target.hpp"

namespace pickcell::sim::internal {

/// Whether renderTarget() draws `target` through the texture path.
bool isTextured(const vision::TargetSpec& target);

/// Throws std::invalid_argument for a textured target that cannot be drawn (bad dictionary, sizes).
void validateTexturedTarget(const vision::TargetSpec& target);

/// The board as drawn flat: 8-bit, 0 black, 255 white, covering the squares exactly (target frame
/// x in [0, (cols + 1) * spacing], y likewise; texel (i, j) covers [i, i + 1) * texel_mm).
struct BoardTexture {
  cv::Mat image;
  double texel_mm = 0;
};
BoardTexture drawBoardTexture(const vision::TargetSpec& target);

/// The noise-free, unblurred grey levels (CV_32F, the camera's size) of a textured target.
cv::Mat renderTextureLevels(const PixelRayGrid& rays, const vision::TargetSpec& target,
                            const geometry::Transform& camera_T_target,
                            const RenderOptions& options);

}  // namespace pickcell::sim::internal
