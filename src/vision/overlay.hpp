// The overlay of a cycle record: what the camera saw with what the cycle made of it, so a person
// can tell at a glance why a pick went wrong. On a colour copy of the grey image it draws the
// detected points (yellow rings), the reprojected target (its object points through the camera
// model at camera_T_target: magenta crosses) and the target's axes (x red, y green, z blue), and
// below the image a text band with the result name and the error text.
//
// Pure: no files, no clock; the image rows keep their pixel coordinates (the band is added below),
// so a drawn point is where the measured one is.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {

/// One grabbed image with what the cycle found in it: what a cycle record keeps and its overlay
/// shows. Shared between threads as a std::shared_ptr<const FrameView>, so it is never changed
/// after it is made (the image is the grabbed buffer, which the drivers never write again).
struct FrameView {
  cv::Mat image;                                 ///< as grabbed: CV_8UC1
  std::vector<Eigen::Vector2d> detected_points;  ///< pixels; empty when nothing was found
  /// The fitted target pose (mm), also when its RMS was over the limit; nullopt before PnP.
  /// Without it neither the reprojection nor the axes are drawn.
  std::optional<geometry::Transform> camera_T_target;
  CameraIntrinsics camera;                     ///< the model the pose was fitted with
  std::vector<Eigen::Vector3d> object_points;  ///< every target point (mm), reprojected
  double axis_length_mm = 0;                   ///< > 0 to draw the axes (overlayAxisLengthMm)
};

/// The band's text.
struct OverlayText {
  std::string result;    ///< e.g. "success", "target_not_found"
  std::string facts;     ///< after the result on its line, e.g. "job 1, request 17, 160 ms"
  std::string detail;    ///< the error text, on the lines below; may be empty
  bool success = false;  ///< the band is green for success, else red
};

/// Sizes the overlay draws with, from the image width (readable on a 640 px image and a
/// 1920 px one alike). Exposed for the tests, which look for what was drawn.
struct OverlayStyle {
  double marker_radius_px = 0;  ///< detected rings, reprojected crosses (half size)
  int line_thickness_px = 0;    ///< rings, crosses and axes
  double font_scale = 0;
  int band_height_px = 0;  ///< the text band below the image
};
OverlayStyle overlayStyle(int image_width, const OverlayText& text);

/// The overlay: CV_8UC3 (BGR), the image's width, its height plus the band. `view.image` is
/// CV_8UC1 (or CV_8UC3; drawn on a copy). Throws std::invalid_argument for an empty image or
/// another type.
cv::Mat drawOverlay(const FrameView& view, const OverlayText& text);

/// The axis length for a target: one feature spacing (circle pitch, square side), or for an
/// AprilTag board the first tag's size.
double overlayAxisLengthMm(const TargetSpec& target);

}  // namespace pickcell::vision
