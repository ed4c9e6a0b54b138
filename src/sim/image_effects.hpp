// What real cells add to a clean image of a board: a specular highlight (glare from a lamp on a
// glossy board or a shiny part) and an object between camera and board (a gripper finger, a cable,
// a part). Applied to a rendered 8-bit grey image after rendering, because both happen in front of
// the sensor: the highlight saturates at 255 and an occluder hides the board, noise or not.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace pickcell::sim {

/// A Gaussian highlight: `peak` grey levels added at `centre_px`, falling off with standard
/// deviation `sigma_px`; the sum is clipped at 255 (the sensor saturates).
struct GlareSpot {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double sigma_px = 50.0;
  double peak = 150.0;
};

/// An opaque object in front of the board: the polygon (image pixels, in order) is painted with
/// `level`; its edge is anti-aliased (OpenCV's LINE_AA fill).
struct Occluder {
  std::vector<Eigen::Vector2d> polygon_px;
  std::uint8_t level = 40;
};

/// Throws std::invalid_argument unless `image` is 8-bit single-channel and sigma_px > 0.
void addGlare(cv::Mat& image, const GlareSpot& glare);
/// Throws std::invalid_argument unless `image` is 8-bit single-channel and the polygon has at
/// least 3 finite points.
void addOccluder(cv::Mat& image, const Occluder& occluder);

}  // namespace pickcell::sim
