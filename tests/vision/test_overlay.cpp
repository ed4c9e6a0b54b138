// The cycle record's overlay on a rendered board: the drawn marks are found by their colour
// (the image is grey, so any coloured pixel was drawn) and must sit where the detection, the
// reprojection and the projected target axes are.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/overlay.hpp"
#include "vision/pnp.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

enum class Mark { kDetected, kReprojected, kAxisX, kAxisY, kAxisZ };

// Classifies a BGR pixel by which colour dominates (anti-aliased edges blend with the grey).
bool isMark(const cv::Vec3b& bgr, Mark mark) {
  const int b = bgr[0], g = bgr[1], r = bgr[2];
  switch (mark) {
    case Mark::kDetected:
      return r > 150 && g > 150 && b < 90;
    case Mark::kReprojected:
      return r > 150 && b > 150 && g < 90;
    case Mark::kAxisX:
      return r > 150 && g < 90 && b < 90;
    case Mark::kAxisY:
      return g > 150 && r < 90 && b < 90;
    case Mark::kAxisZ:
      return b > 150 && r < 90 && g < 90;
  }
  return false;
}

std::vector<Vector2d> pixelsOf(const cv::Mat& overlay, int rows, Mark mark) {
  std::vector<Vector2d> out;
  for (int v = 0; v < rows; ++v) {
    for (int u = 0; u < overlay.cols; ++u) {
      if (isMark(overlay.at<cv::Vec3b>(v, u), mark)) out.emplace_back(u, v);
    }
  }
  return out;
}

double distanceToSegment(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

struct Scene {
  CameraIntrinsics camera = testing::smallCamera();
  TargetSpec target = testing::asymmetricGrid();
  Detection detection;
  PnpResult pnp;
  FrameView view;
  OverlayText text;
};

Scene renderedScene() {
  Scene s;
  const geometry::Transform camera_T_target = geometry::makeTransform(
      geometry::rotZ(geometry::degToRad(8)) * geometry::rotX(geometry::degToRad(20)) *
          geometry::rotY(geometry::degToRad(-10)),
      {-90, -60, 520});
  std::mt19937_64 rng(3);
  s.view.image = sim::renderTarget(s.camera, s.target, camera_T_target, sim::RenderOptions{}, rng);
  s.detection = detectTarget(s.view.image, s.target);
  s.pnp = estimatePose(s.camera, objectPoints(s.target), s.detection, featureRadiusMm(s.target));
  s.view.detected_points = s.detection.image_points;
  s.view.camera_T_target = s.pnp.camera_T_target;
  s.view.camera = s.camera;
  s.view.object_points = objectPoints(s.target);
  s.view.axis_length_mm = 3 * overlayAxisLengthMm(s.target);
  s.text.result = "poor_detection";
  s.text.detail = "reprojection RMS 1.234 px exceeds the limit 1.000 px";
  return s;
}

// How much of a pixel a mark's colour covers (0..1), whatever the grey under it: an anti-aliased
// pixel is a * colour + (1 - a) * grey, and the channels the colour lacks keep the grey alone.
double coverage(const cv::Vec3b& bgr, Mark mark) {
  const int b = bgr[0], g = bgr[1], r = bgr[2];
  if (mark == Mark::kDetected) return (std::min(r, g) - b) / 255.0;
  return (std::min(r, b) - g) / 255.0;  // kReprojected
}

// Coverage-weighted centroid of a mark's pixels within `radius` of `centre`, and their weight.
Vector2d centroidNear(const cv::Mat& overlay, Mark mark, const Vector2d& centre, double radius,
                      double* weight) {
  Vector2d sum = Vector2d::Zero();
  *weight = 0;
  const int r = static_cast<int>(std::ceil(radius));
  for (int v = static_cast<int>(centre.y()) - r; v <= static_cast<int>(centre.y()) + r + 1; ++v) {
    for (int u = static_cast<int>(centre.x()) - r; u <= static_cast<int>(centre.x()) + r + 1; ++u) {
      if ((Vector2d(u, v) - centre).norm() > radius) continue;
      const double w = std::max(0.0, coverage(overlay.at<cv::Vec3b>(v, u), mark));
      sum += w * Vector2d(u, v);
      *weight += w;
    }
  }
  return *weight > 0 ? Vector2d(sum / *weight) : Vector2d::Constant(-1e9);
}

TEST(Overlay, AxesStartAtTheProjectedTargetOrigin) {
  const Scene s = renderedScene();
  ASSERT_TRUE(s.detection.found) << s.detection.failure;
  ASSERT_TRUE(s.pnp.ok) << s.pnp.failure;
  const cv::Mat overlay = drawOverlay(s.view, s.text);
  const OverlayStyle style = overlayStyle(s.view.image.cols, s.text);
  const Vector2d origin = project(s.camera, s.pnp.camera_T_target * Vector3d::Zero());
  const double l = s.view.axis_length_mm;
  const std::pair<Mark, Vector3d> axes[] = {
      {Mark::kAxisX, {l, 0, 0}}, {Mark::kAxisY, {0, l, 0}}, {Mark::kAxisZ, {0, 0, l}}};
  for (const auto& [mark, end_mm] : axes) {
    const Vector2d tip = project(s.camera, s.pnp.camera_T_target * end_mm);
    const std::vector<Vector2d> pixels = pixelsOf(overlay, s.view.image.rows, mark);
    ASSERT_GT(pixels.size(), 20u) << static_cast<int>(mark);
    double nearest_origin = std::numeric_limits<double>::infinity();
    double nearest_tip = nearest_origin;
    for (const Vector2d& p : pixels) {
      // Every pixel of the axis lies on the projected segment origin -> tip.
      EXPECT_LT(distanceToSegment(p, origin, tip), style.line_thickness_px + 1.5)
          << p.transpose() << " axis " << static_cast<int>(mark);
      nearest_origin = std::min(nearest_origin, (p - origin).norm());
      nearest_tip = std::min(nearest_tip, (p - tip).norm());
    }
    // x is drawn last and so reaches the origin itself; y and z end under it.
    EXPECT_LT(nearest_origin, mark == Mark::kAxisX ? 1.5 : style.line_thickness_px + 3.0);
    EXPECT_LT(nearest_tip, 1.5);
  }
}

TEST(Overlay, DetectedAndReprojectedPointsAreWhereTheyWereMeasured) {
  const Scene s = renderedScene();
  ASSERT_TRUE(s.detection.found) << s.detection.failure;
  const cv::Mat overlay = drawOverlay(s.view, s.text);
  const OverlayStyle style = overlayStyle(s.view.image.cols, s.text);
  const double window = style.marker_radius_px + style.line_thickness_px + 1.0;
  const Vector2d origin = project(s.camera, s.pnp.camera_T_target * Vector3d::Zero());
  const double l = s.view.axis_length_mm;
  const auto underAnAxis = [&](const Vector2d& p) {
    for (const Vector3d& end : {Vector3d(l, 0, 0), Vector3d(0, l, 0), Vector3d(0, 0, l)}) {
      const Vector2d tip = project(s.camera, s.pnp.camera_T_target * end);
      if (distanceToSegment(p, origin, tip) < window + style.line_thickness_px + 1) return true;
    }
    return false;
  };
  int checked = 0;
  for (std::size_t k = 0; k < s.detection.image_points.size(); ++k) {
    const Vector2d& point = s.detection.image_points[k];
    if (underAnAxis(point)) continue;  // drawn over by the axes
    double weight = 0;
    // A full ring is symmetric about its centre: its centroid is the detected point.
    const Vector2d ring = centroidNear(overlay, Mark::kDetected, point, window, &weight);
    ASSERT_GT(weight, 5.0) << "no ring around point " << k;
    EXPECT_LT((ring - point).norm(), 0.15) << "point " << k;
    const Vector2d reprojected = project(
        s.camera,
        s.pnp.camera_T_target *
            objectPoints(s.target)[static_cast<std::size_t>(s.detection.object_indices[k])]);
    const Vector2d cross =
        centroidNear(overlay, Mark::kReprojected, reprojected, style.marker_radius_px, &weight);
    ASSERT_GT(weight, 2.0) << "no cross at point " << k;
    // The ring is centred on the detection, not the reprojection: it hides the cross tips a
    // little unevenly.
    EXPECT_LT((cross - reprojected).norm(), 0.3) << "point " << k;
    ++checked;
  }
  EXPECT_GT(checked, 20);
  // Away from every mark the image is the grey original.
  const cv::Vec3b corner = overlay.at<cv::Vec3b>(2, 2);
  const std::uint8_t grey = s.view.image.at<std::uint8_t>(2, 2);
  EXPECT_EQ(corner, cv::Vec3b(grey, grey, grey));
}

TEST(Overlay, BandBelowTheImageCarriesTheText) {
  Scene s = renderedScene();
  const cv::Mat short_text = drawOverlay(s.view, s.text);
  ASSERT_EQ(short_text.type(), CV_8UC3);
  EXPECT_EQ(short_text.cols, s.view.image.cols);
  ASSERT_GT(short_text.rows, s.view.image.rows);
  // The band: the failure colour with white text in it.
  const cv::Mat band = short_text.rowRange(s.view.image.rows, short_text.rows);
  int white = 0;
  for (int v = 0; v < band.rows; ++v) {
    for (int u = 0; u < band.cols; ++u)
      white += band.at<cv::Vec3b>(v, u) == cv::Vec3b(255, 255, 255);
  }
  EXPECT_GT(white, 50);
  EXPECT_GT(band.at<cv::Vec3b>(0, 0)[2], band.at<cv::Vec3b>(0, 0)[1]);  // reddish: a failure
  // A long reason wraps onto more lines instead of running off the image.
  s.text.detail = std::string(300, 'a');
  for (std::size_t i = 7; i < s.text.detail.size(); i += 8) s.text.detail[i] = ' ';
  EXPECT_GT(drawOverlay(s.view, s.text).rows, short_text.rows);
  // A success without a reason: one line, green.
  s.text.success = true;
  s.text.detail.clear();
  const cv::Mat ok = drawOverlay(s.view, s.text);
  EXPECT_LT(ok.rows, short_text.rows);
  const cv::Vec3b ok_band = ok.at<cv::Vec3b>(s.view.image.rows, 0);
  EXPECT_GT(ok_band[1], ok_band[2]);
}

TEST(Overlay, WithoutAPoseOnlyTheDetectionIsDrawn) {
  Scene s = renderedScene();
  s.view.camera_T_target.reset();
  const cv::Mat overlay = drawOverlay(s.view, s.text);
  EXPECT_GT(pixelsOf(overlay, s.view.image.rows, Mark::kDetected).size(), 100u);
  EXPECT_TRUE(pixelsOf(overlay, s.view.image.rows, Mark::kReprojected).empty());
  EXPECT_TRUE(pixelsOf(overlay, s.view.image.rows, Mark::kAxisX).empty());
  // Points that are no pixels (NaN, far away) are skipped, not drawn or crashed on.
  s.view.detected_points = {{std::nan(""), 5.0}, {1e12, -1e12}};
  EXPECT_NO_THROW(drawOverlay(s.view, s.text));
}

TEST(Overlay, RefusesImagesItCannotDraw) {
  FrameView view;
  EXPECT_THROW(drawOverlay(view, {}), std::invalid_argument);
  view.image = cv::Mat(10, 10, CV_16UC1, cv::Scalar(0));
  EXPECT_THROW(drawOverlay(view, {}), std::invalid_argument);
}

}  // namespace
}  // namespace pickcell::vision
