// The texture path of the renderer (ChArUco boards): the board texture OpenCV draws has its
// squares exactly on texel boundaries, edge pixels take their area coverage, the board lands
// where the full lens model projects it, and polarity, noise and bad targets behave as for the
// analytic path.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "sim/render_texture.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::Transform;
using vision::TargetSpec;

// 8 x 11 squares of 15 mm, 11 mm DICT_5X5_100 markers (config/charuco-board.yaml).
TargetSpec board() {
  TargetSpec t;
  t.type = vision::TargetType::kCharuco;
  t.cols = 7;
  t.rows = 10;
  t.spacing_mm = 15;
  t.marker_mm = 11;
  t.dictionary = "DICT_5X5_100";
  return t;
}

RenderOptions exact() {
  RenderOptions o;
  o.blur_sigma_px = 0;
  o.noise_sigma = 0;
  return o;
}

// 1 mm = 1 px at 1 m: the board facing the camera with its origin at pixel (u0, v0).
vision::CameraIntrinsics unitCamera() {
  return testing::makeCamera(400, 300, 1000, 1000, 200, 150);
}
Transform facing(double u0, double v0) {
  return makeTransform(geometry::Matrix3::Identity(), Vector3d(u0 - 200, v0 - 150, 1000));
}

TEST(RenderTexture, TextureHasTheSquaresOnTexelBoundaries) {
  const internal::BoardTexture texture = internal::drawBoardTexture(board());
  const int p = static_cast<int>(std::lround(15.0 / texture.texel_mm));
  ASSERT_EQ(texture.image.cols, 8 * p);
  ASSERT_EQ(texture.image.rows, 11 * p);
  EXPECT_NEAR(texture.texel_mm * p, 15.0, 1e-12);
  const auto at = [&](int i, int j) { return texture.image.at<unsigned char>(j, i); };
  // Square (0, 0), at the frame origin, is black; (1, 0) white with a 2 mm gap to its marker.
  EXPECT_EQ(at(p / 2, p / 2), 0);
  EXPECT_EQ(at(p - 1, 1), 0);
  EXPECT_EQ(at(p, 1), 255);
  EXPECT_EQ(at(p, p - 1), 255);
  EXPECT_EQ(at(p + p * 2 / 15 + 2, p / 2), 0);  // the marker's black border
  EXPECT_EQ(at(p / 2, p), 255);                 // square (0, 1) white
  EXPECT_EQ(at(p + p / 2, p + 1), 0);           // square (1, 1) black
}

TEST(RenderTexture, EdgePixelsTakeTheirAreaCoverage) {
  const RenderOptions o = exact();  // paper 210, black 30, background 60
  std::mt19937_64 rng(1);
  for (const double shift : {0.0, 0.25, 0.5}) {
    // Board x = 0 (the black square's left edge) at u = 100 + shift: pixel 100 spans
    // [99.5, 100.5], so (0.5 - shift) of it is black.
    const cv::Mat image = renderTarget(unitCamera(), board(), facing(100 + shift, 50), o, rng);
    const double black = 0.5 - shift;
    EXPECT_NEAR(image.at<unsigned char>(57, 100), black * 30 + (1 - black) * 210, 1.5) << shift;
    EXPECT_EQ(image.at<unsigned char>(57, 105), 30);
    EXPECT_EQ(image.at<unsigned char>(57, 95), 210);  // paper margin
    EXPECT_EQ(image.at<unsigned char>(57, 80), 60);   // beyond the 15 mm margin
  }
}

TEST(RenderTexture, BoardLandsWhereTheDistortedLensProjectsIt) {
  const vision::CameraIntrinsics camera = testing::strongBarrelCamera();
  const TargetSpec t = board();
  const geometry::Matrix3 r = geometry::rotY(degToRad(20)) * geometry::rotX(degToRad(-25));
  const Transform pose = makeTransform(r, Vector3d(-10, 0, 330) - r * Vector3d(60, 82.5, 0));
  std::mt19937_64 rng(2);
  const cv::Mat image = renderTarget(camera, t, pose, exact(), rng);
  int checked = 0;
  for (int y = 0; y <= t.rows; ++y) {
    for (int x = 0; x <= t.cols; ++x) {
      const double s = t.spacing_mm;
      // Black squares (x + y even) at their centre; white ones in the 2 mm gap at their edge.
      const bool black = (x + y) % 2 == 0;
      const Vector3d point((x + 0.5) * s, black ? (y + 0.5) * s : y * s + 1.0, 0);
      const Vector2d p = vision::project(camera, pose * point);
      const int u = static_cast<int>(std::lround(p.x()));
      const int v = static_cast<int>(std::lround(p.y()));
      if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
      EXPECT_EQ(image.at<unsigned char>(v, u), black ? 30 : 210) << "square " << x << ", " << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 70);
}

TEST(RenderTexture, LightOnDarkSwapsTheLevelsAndNoiseIsSeeded) {
  RenderOptions o = exact();
  std::mt19937_64 rng(3);
  const cv::Mat normal = renderTarget(unitCamera(), board(), facing(120, 60), o, rng);
  o.light_on_dark = true;
  const cv::Mat swapped = renderTarget(unitCamera(), board(), facing(120, 60), o, rng);
  // Inside the board the two add up to paper + black (210 + 30) everywhere, edges included.
  int differing = 0;
  for (int v = 62; v < 60 + 165 - 2; ++v) {
    for (int u = 122; u < 120 + 120 - 2; ++u) {
      const int sum = normal.at<unsigned char>(v, u) + swapped.at<unsigned char>(v, u);
      differing += std::abs(sum - 240) > 1 ? 1 : 0;
    }
  }
  EXPECT_EQ(differing, 0);

  RenderOptions noisy;  // blur 0.6, noise 2
  std::mt19937_64 a(7);
  std::mt19937_64 b(7);
  const cv::Mat first = renderTarget(unitCamera(), board(), facing(120, 60), noisy, a);
  const cv::Mat second = renderTarget(unitCamera(), board(), facing(120, 60), noisy, b);
  EXPECT_EQ(cv::norm(first, second, cv::NORM_INF), 0.0);
  std::mt19937_64 c(7);
  c();  // one draw per frame
  EXPECT_EQ(a(), c());
  const cv::Mat other = renderTarget(unitCamera(), board(), facing(120, 60), noisy, a);
  EXPECT_GT(cv::norm(first, other, cv::NORM_INF), 0.0);
}

TEST(RenderTexture, BadCharucoTargetsAreRejected) {
  std::mt19937_64 rng(4);
  const RenderOptions o = exact();
  TargetSpec t = board();
  t.dictionary = "DICT_5X5_99";
  EXPECT_THROW(renderTarget(unitCamera(), t, facing(100, 50), o, rng), std::invalid_argument);
  t = board();
  t.dictionary = "DICT_4X4_50";
  t.rows = t.cols = 11;  // 72 markers
  EXPECT_THROW(renderTarget(unitCamera(), t, facing(100, 50), o, rng), std::invalid_argument);
  t = board();
  t.marker_mm = 15;
  EXPECT_THROW(renderTarget(unitCamera(), t, facing(100, 50), o, rng), std::invalid_argument);

  const BoardRectangle r = boardRectangle(board(), o);  // margin: one square
  EXPECT_DOUBLE_EQ(r.x_min, -15);
  EXPECT_DOUBLE_EQ(r.y_min, -15);
  EXPECT_DOUBLE_EQ(r.x_max, 135);
  EXPECT_DOUBLE_EQ(r.y_max, 180);
}

TEST(RenderTexture, FullHdFrameTime) {
  const vision::CameraIntrinsics camera = testing::fullHdCamera();
  const PixelRayGrid rays(camera);
  const TargetSpec t = board();
  const Transform pose = makeTransform(geometry::rotX(degToRad(20)), Vector3d(-60, -80, 600));
  std::mt19937_64 rng(5);
  const auto start = std::chrono::steady_clock::now();
  const cv::Mat image = renderTarget(rays, t, pose, RenderOptions{}, rng);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "[ report ] charuco 8 x 11 texture render, 1920 x 1200, board 480 x 660 px: "
      "%.0f ms\n",
      ms);
  EXPECT_EQ(image.cols, 1920);
  EXPECT_GT(cv::mean(image)[0], 60.0);
}

}  // namespace
}  // namespace pickcell::sim
