// The coarse-to-fine search's behaviour (its timings are in tests/benchmark, program
// pickcell-bench-detection): the chessboard pre-check counts a board's corners and little else,
// an image without the target is turned down by the pre-checks, and a 1920 x 1200 chessboard
// found on the downscaled image comes back refined on the full image.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/detector_internal.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::Transform;
using testing::makeGrid;

std::string vispImage(const std::string& folder, int n) {
  return std::string(PICKCELL_DATA_DIR) + "/visp/" + folder + "/franka_image-" +
         std::to_string(n) + ".png";
}

cv::Mat readGray(const std::string& path) {
  const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(image.empty()) << path;
  return image;
}

double millisecondsOf(const cv::Mat& image, const TargetSpec& t, Detection* d) {
  const auto start = std::chrono::steady_clock::now();
  *d = detectTarget(image, t);
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

TEST(DetectorPreCheck, CountsTheRealBoardsCornersAndFewJunctionsElsewhere) {
  const TargetSpec board = makeGrid(TargetType::kChessboard, 6, 9, 23.6);
  for (int n = 1; n <= 8; ++n) {
    // The 9 x 6 board's 54 inner corners, in every eye-in-hand view.
    const int on_board = internal::saddlePointCount(readGray(vispImage("data-eye-in-hand", n)));
    EXPECT_GE(on_board, 54) << "eye-in-hand image " << n;
    EXPECT_LE(on_board, 70) << "eye-in-hand image " << n;
    // A robot cell with an AprilTag: a few junctions of the tag's cells.
    const int elsewhere = internal::saddlePointCount(readGray(vispImage("data-eye-to-hand", n)));
    EXPECT_LT(elsewhere, internal::minSaddlePoints(board)) << "eye-to-hand image " << n;
    std::printf("[ report ] ViSP image %d: %d junctions on the chessboard view, %d on the tag view\n",
                n, on_board, elsewhere);
  }
}

TEST(DetectorPreCheck, ImagesWithoutTheTargetAreTurnedDownByThePreChecks) {
  const CameraIntrinsics camera =
      testing::makeCamera(1920, 1200, 1800, 1800, 958, 603, {-0.1, 0.02, 0, 0, 0});
  std::mt19937_64 rng(7);
  sim::RenderOptions noisy;
  noisy.noise_sigma = 6.0;
  // The board rendered far outside the view: an empty, noisy scene.
  const TargetSpec chessboard = makeGrid(TargetType::kChessboard, 7, 10, 25.0);
  const cv::Mat empty = sim::renderTarget(
      camera, chessboard, makeTransform(geometry::Matrix3::Identity(), {5000, 0, 800}), noisy, rng);
  for (const TargetSpec& t : {chessboard, testing::asymmetricGrid(),
                              makeGrid(TargetType::kCirclesSymmetric, 6, 9, 22.0, 11.0)}) {
    Detection d;
    const double ms = millisecondsOf(empty, t, &d);
    EXPECT_FALSE(d.found) << targetTypeName(t.type);
    const bool pre_checked = d.failure.find("pre-check") != std::string::npos ||
                             d.failure.find("finer levels skipped") != std::string::npos;
    EXPECT_TRUE(pre_checked) << d.failure;
    // A loose bound (the benchmark measures): the thorough search takes 0.2 to 6 s here.
    EXPECT_LT(ms, 500.0) << targetTypeName(t.type) << ": " << d.failure;
    std::printf("[ report ] empty 1920 x 1200 scene, %s wanted: not found in %.0f ms\n",
                std::string(targetTypeName(t.type)).c_str(), ms);
  }
  // The real tag scene holds no chessboard: turned down before the slow search.
  Detection d;
  const double ms = millisecondsOf(readGray(vispImage("data-eye-to-hand", 1)),
                                   makeGrid(TargetType::kChessboard, 6, 9, 23.6), &d);
  EXPECT_FALSE(d.found);
  EXPECT_NE(d.failure.find("pre-check"), std::string::npos) << d.failure;
  EXPECT_LT(ms, 500.0);
}

TEST(DetectorCoarseToFine, FullHdChessboardRefinedOnTheFullImage) {
  // 17 x 12 corners, 16 mm squares at 0.9 m with fx 1800: 32 px squares, found on 960 x 600.
  const CameraIntrinsics camera =
      testing::makeCamera(1920, 1200, 1800, 1800, 958, 603, {-0.1, 0.02, 0, 0, 0});
  const TargetSpec t = makeGrid(TargetType::kChessboard, 12, 17, 16.0);
  Vector3d centre = Vector3d::Zero();
  for (const auto& p : objectPoints(t)) centre += p;
  centre /= t.pointCount();
  const Transform pose = makeTransform(geometry::rotZ(degToRad(8.0)) * geometry::rotX(degToRad(25.0)),
                                       Vector3d(40, -30, 900)) *
                         makeTransform(geometry::Matrix3::Identity(), -centre);
  std::mt19937_64 rng(3);
  const cv::Mat image = sim::renderTarget(camera, t, pose, sim::RenderOptions(), rng);
  Detection d;
  const double ms = millisecondsOf(image, t, &d);
  ASSERT_TRUE(d.found) << d.failure;
  double worst = 0;
  double sum = 0;
  const auto obj = objectPoints(t);
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    const Vector2d truth = project(camera, pose * obj[static_cast<std::size_t>(d.object_indices[k])]);
    const double e = (d.image_points[k] - truth).norm();
    worst = std::max(worst, e);
    sum += e * e;
  }
  const double rms = std::sqrt(sum / static_cast<double>(d.image_points.size()));
  std::printf("[ report ] 17 x 12 chessboard on 1920 x 1200: rms %.3f px, max %.3f px, %.0f ms\n",
              rms, worst, ms);
  // Corners of the half-scale search are ~0.3-1 px off; refined on the full image, hundredths.
  EXPECT_LT(rms, 0.08);
  EXPECT_LT(worst, 0.2);
  EXPECT_LT(ms, 1000.0);
}

}  // namespace
}  // namespace pickcell::vision
