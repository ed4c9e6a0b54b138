// Hard rendered ChArUco views (strong barrel and pincushion distortion, low contrast, heavy blur
// and noise, light-on-dark, small markers, half out of view), against OpenCV's plain pipeline
// (cv::aruco::detectMarkers with default parameters, then interpolateCornersCharuco). Wherever
// OpenCV gets at least 6 corners, pickcell must find the board too, and every corner pickcell
// returns must be within 0.3 px of its truth (0.5 px for small markers, 1 px under heavy noise or
// low contrast: the refinement window, kept inside the gap between a corner and its markers, is
// only 5-7 px wide there; a wrong id would be a whole square, 13-40 px, off). Both counts are
// printed for the README.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::Transform;

// 8 x 11 squares of 15 mm, 11 mm DICT_5X5_100 markers (config/charuco-board.yaml).
TargetSpec board() {
  TargetSpec t;
  t.type = TargetType::kCharuco;
  t.cols = 7;
  t.rows = 10;
  t.spacing_mm = 15;
  t.marker_mm = 11;
  t.dictionary = "DICT_5X5_100";
  return t;
}

CameraIntrinsics lens(double fx, double k1) {
  return testing::makeCamera(1022, 768, fx, fx * 1.001, 517.0, 380.0, {k1, 0.0, 0.0, 0.0, 0.0});
}

struct View {
  Vector3d centre;  // of the board, camera frame, mm
  double roll_deg, tilt_deg, axis_deg;
};

Transform poseAt(const TargetSpec& t, const View& v) {
  const Vector3d board_centre((t.cols + 1) * t.spacing_mm / 2, (t.rows + 1) * t.spacing_mm / 2, 0);
  const geometry::Matrix3 tilt = geometry::rotZ(degToRad(v.axis_deg)) *
                                 geometry::rotX(degToRad(v.tilt_deg)) *
                                 geometry::rotZ(-degToRad(v.axis_deg));
  return geometry::makeTransform(geometry::rotZ(degToRad(v.roll_deg)) * tilt, v.centre) *
         geometry::makeTransform(geometry::Matrix3::Identity(), -board_centre);
}

// OpenCV's plain pipeline: the number of ChArUco corners it interpolates.
int openCvCorners(const cv::Mat& image, const TargetSpec& t) {
  const auto board = cv::aruco::CharucoBoard::create(
      t.cols + 1, t.rows + 1, static_cast<float>(t.spacing_mm), static_cast<float>(t.marker_mm),
      cv::aruco::getPredefinedDictionary(arucoDictionary(t.dictionary)->opencv_id));
  std::vector<std::vector<cv::Point2f>> markers;
  std::vector<int> ids;
  cv::aruco::detectMarkers(image, board->dictionary, markers, ids);
  if (ids.empty()) return 0;
  std::vector<cv::Point2f> corners;
  std::vector<int> corner_ids;
  return cv::aruco::interpolateCornersCharuco(markers, ids, image, board, corners, corner_ids);
}

struct Condition {
  std::string name;
  CameraIntrinsics camera;
  sim::RenderOptions options;
  std::vector<View> views;
  double limit_px = 0.3;  // largest corner error allowed
};

struct Tally {
  int views = 0;
  int opencv = 0;
  int pickcell = 0;
  int opencv_corners = 0;
  int pickcell_corners = 0;
  double worst_px = 0;
};

Tally runCondition(const Condition& c, std::uint64_t seed) {
  const TargetSpec t = board();
  const std::vector<Vector3d> object = objectPoints(t);
  const sim::PixelRayGrid rays(c.camera);
  std::mt19937_64 rng(seed);
  Tally tally;
  for (const View& v : c.views) {
    const Transform pose = poseAt(t, v);
    const cv::Mat image = sim::renderTarget(rays, t, pose, c.options, rng);
    const int opencv = openCvCorners(image, t);
    const Detection d = detectTarget(image, t);
    double worst = 0;
    for (std::size_t k = 0; k < d.image_points.size(); ++k) {
      const Vector3d& p = object[static_cast<std::size_t>(d.object_indices[k])];
      worst = std::max(worst, (d.image_points[k] - project(c.camera, pose * p)).norm());
    }
    const std::string what = c.name + ", view roll " + std::to_string(v.roll_deg);
    EXPECT_LT(worst, c.limit_px) << what;
    tally.worst_px = std::max(tally.worst_px, worst);
    if (opencv >= 6) {
      EXPECT_TRUE(d.found) << what << ": " << d.failure;
    }
    ++tally.views;
    tally.opencv += opencv >= 6 ? 1 : 0;
    tally.pickcell += d.found ? 1 : 0;
    tally.opencv_corners += opencv;
    tally.pickcell_corners += static_cast<int>(d.image_points.size());
  }
  std::printf(
      "[ report ] %-38s pickcell %d/%d (%3d corners, worst %.2f px)  OpenCV %d/%d (%3d "
      "corners)\n",
      c.name.c_str(), tally.pickcell, tally.views, tally.pickcell_corners, tally.worst_px,
      tally.opencv, tally.views, tally.opencv_corners);
  return tally;
}

sim::RenderOptions plain() {
  sim::RenderOptions o;
  o.blur_sigma_px = 0.7;
  o.noise_sigma = 2.0;
  return o;
}

// Views that fill most of the 1022 x 768 frame, off-centre.
std::vector<View> filling(double distance_mm) {
  return {{{10, -8, distance_mm}, 3, 15, 20},
          {{-12, 10, distance_mm * 1.05}, -80, 25, 120},
          {{14, 10, distance_mm * 0.95}, 100, 10, -40}};
}

std::vector<View> ordinary() {
  return {
      {{-20, 10, 450}, 5, 20, 30}, {{30, -20, 520}, -100, 35, 80}, {{-40, -15, 400}, 170, 15, -60}};
}

TEST(DetectorCharucoHard, AgainstOpenCvsPlainPipeline) {
  sim::RenderOptions low = plain();
  low.background = 95;
  low.board = 150;
  low.feature = 110;  // 40 grey levels
  low.noise_sigma = 2.5;
  sim::RenderOptions rough = plain();
  rough.blur_sigma_px = 1.6;
  rough.noise_sigma = 7.0;
  sim::RenderOptions inverted = plain();
  inverted.light_on_dark = true;
  const std::vector<Condition> conditions = {
      {"barrel k1 -0.3, filling the frame", lens(1100, -0.3), plain(), filling(230)},
      {"pincushion k1 +0.3, filling the frame", lens(1100, 0.3), plain(), filling(290)},
      {"low contrast (40 grey levels)", lens(1000, -0.12), low, ordinary(), 1.0},
      {"blur 1.6 px, noise 7", lens(1000, -0.12), rough, ordinary(), 1.0},
      {"light-on-dark", lens(1000, -0.05), inverted, ordinary()},
      // Squares ~19 px, markers ~14 px: 2 px per marker bit.
      {"small: markers ~14 px",
       lens(1000, -0.05),
       plain(),
       {{{-60, 40, 800}, 4, 10, 30}, {{90, -50, 850}, -12, 30, 100}, {{10, 70, 780}, 15, 35, -20}},
       0.5},
      // Squares ~13 px, markers ~9.5 px: under 1.5 px per bit, beyond both.
      {"tiny: markers ~9.5 px",
       lens(1000, -0.05),
       plain(),
       {{{-60, 40, 1150}, 4, 10, 30},
        {{90, -50, 1250}, -12, 30, 100},
        {{10, 70, 1100}, 15, 35, -20}}},
      {"half out of view",
       lens(1000, -0.12),
       plain(),
       {{{190, 0, 450}, 10, 20, 30},
        {{-30, 170, 480}, -95, 25, 0},
        {{-200, -60, 430}, 30, 15, 90}}},
  };
  Tally total;
  for (std::size_t i = 0; i < conditions.size(); ++i) {
    const Tally t = runCondition(conditions[i], 40 + i);
    total.views += t.views;
    total.opencv += t.opencv;
    total.pickcell += t.pickcell;
  }
  std::printf("[ report ] all hard views: pickcell %d/%d, OpenCV %d/%d\n", total.pickcell,
              total.views, total.opencv, total.views);
  EXPECT_GE(total.pickcell, total.opencv);
  EXPECT_GT(total.opencv, 0);
}

}  // namespace
}  // namespace pickcell::vision
