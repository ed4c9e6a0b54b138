// The renderer is the ground truth of every vision and calibration test, so it is checked against
// independent geometry: circle images against polygons of projected boundary points, chessboard
// corners against projected corners.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "sim/render.hpp"
#include "vision/target.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::vision {
using namespace pickcell::sim;  // the renderer draws the test images
namespace {

using geometry::degToRad;
using geometry::makeTransform;
using geometry::rotX;
using geometry::rotY;
using geometry::rotZ;
using geometry::Transform;

TargetSpec circleGrid(TargetType type) {
  TargetSpec t;
  t.type = type;
  t.rows = 4;
  t.cols = 3;
  t.spacing_mm = 20.0;
  t.diameter_mm = 12.0;
  return t;
}

RenderOptions exactOptions() {
  RenderOptions o;
  o.blur_sigma_px = 0;
  o.noise_sigma = 0;
  return o;
}

// The board tilted about two axes and placed so the grid covers the distorted image corner region.
Transform tiltedPose(const TargetSpec& target) {
  const auto points = objectPoints(target);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : points) centre += p;
  centre /= static_cast<double>(points.size());
  const geometry::Matrix3 r = rotY(degToRad(25)) * rotX(degToRad(-30)) * rotZ(degToRad(10));
  return makeTransform(r, Eigen::Vector3d(35, -20, 380) - r * centre);
}

struct Moments {
  double area = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
};

// Area centroid of the polygon of many projected boundary points of the disk: independent of the
// renderer's ray casting (forward projection only).
Moments analyticDiskImage(const CameraIntrinsics& camera, const Transform& camera_T_target,
                          const Eigen::Vector3d& centre, double radius) {
  constexpr int kVertices = 4096;
  std::vector<Eigen::Vector2d> poly;
  for (int k = 0; k < kVertices; ++k) {
    const double a = 2 * geometry::kPi * k / kVertices;
    const Eigen::Vector3d p = centre + radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    poly.push_back(project(camera, camera_T_target * p));
  }
  double area2 = 0;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int k = 0; k < kVertices; ++k) {
    const auto& p = poly[static_cast<std::size_t>(k)];
    const auto& q = poly[static_cast<std::size_t>((k + 1) % kVertices)];
    const double cross = p.x() * q.y() - q.x() * p.y();
    area2 += cross;
    sum += (p + q) * cross;
  }
  Moments m;
  m.area = std::abs(area2) / 2;
  m.centroid = sum / (3 * area2);
  return m;
}

// Intensity-weighted centroid of (board level - grey) in a window that holds one dark circle.
Moments renderedDisk(const cv::Mat& image, const Eigen::Vector2d& around, double half_window,
                     double board_level, double contrast) {
  Moments m;
  const int u0 = static_cast<int>(std::floor(around.x() - half_window));
  const int u1 = static_cast<int>(std::ceil(around.x() + half_window));
  const int v0 = static_cast<int>(std::floor(around.y() - half_window));
  const int v1 = static_cast<int>(std::ceil(around.y() + half_window));
  for (int v = v0; v <= v1; ++v) {
    for (int u = u0; u <= u1; ++u) {
      const double w = (board_level - image.at<std::uint8_t>(v, u)) / contrast;
      m.area += w;
      m.centroid += w * Eigen::Vector2d(u, v);
    }
  }
  m.centroid /= m.area;
  return m;
}

struct CentroidErrors {
  double max_px = 0;
  double max_area_relative = 0;
};

CentroidErrors measureCircles(const CameraIntrinsics& camera, const TargetSpec& target,
                              const Transform& camera_T_target, const RenderOptions& options) {
  std::mt19937_64 rng(7);
  const cv::Mat image = renderTarget(camera, target, camera_T_target, options, rng);
  CentroidErrors errors;
  const double radius = target.diameter_mm / 2;
  for (const auto& centre : objectPoints(target)) {
    const Moments truth = analyticDiskImage(camera, camera_T_target, centre, radius);
    // Generous window: the disk's image radius plus a few pixels, inside the board's margin.
    const double half = std::sqrt(truth.area / geometry::kPi) * 1.6 + 3;
    const Moments seen =
        renderedDisk(image, truth.centroid, half, options.board, options.board - options.feature);
    errors.max_px = std::max(errors.max_px, (seen.centroid - truth.centroid).norm());
    errors.max_area_relative =
        std::max(errors.max_area_relative, std::abs(seen.area / truth.area - 1));
  }
  return errors;
}

TEST(Render, CircleCentroidsMatchTheTrueDiskImageWithDistortionAndTilt) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  for (auto type : {TargetType::kCirclesAsymmetric, TargetType::kCirclesSymmetric}) {
    const TargetSpec target = circleGrid(type);
    const CentroidErrors e = measureCircles(camera, target, tiltedPose(target), exactOptions());
    EXPECT_LT(e.max_px, 0.005) << targetTypeName(type);
    // Coverage is area: the grey-level mass of each circle is its image area.
    EXPECT_LT(e.max_area_relative, 2e-3) << targetTypeName(type);
  }
}

TEST(Render, CircleCentroidsFrontoParallelAtSubpixelOffsets) {
  CameraIntrinsics camera = testing::strongBarrelCamera();
  camera.distortion = {};
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  // A quarter-pixel shift: catches a half-pixel convention error or a biased sample pattern.
  for (double shift_mm : {0.0, 0.11, 0.23}) {
    const Transform pose =
        makeTransform(rotZ(degToRad(3)), Eigen::Vector3d(-30 + shift_mm, -25, 450));
    const CentroidErrors e = measureCircles(camera, target, pose, exactOptions());
    EXPECT_LT(e.max_px, 0.005) << "shift " << shift_mm;
  }
}

TEST(Render, BlurKeepsCircleCentroids) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  RenderOptions options = exactOptions();
  options.blur_sigma_px = 0.8;
  const CentroidErrors e = measureCircles(camera, target, tiltedPose(target), options);
  EXPECT_LT(e.max_px, 0.005);
}

TEST(Render, ChessboardCornersMatchProjectedCorners) {
  CameraIntrinsics camera = testing::strongBarrelCamera();
  camera.distortion = {-0.12, 0.05, 5e-4, -3e-4, 0.0};
  TargetSpec target;
  target.type = TargetType::kChessboard;
  target.rows = 5;
  target.cols = 6;
  target.spacing_mm = 18;
  RenderOptions options = exactOptions();
  options.blur_sigma_px = 1.0;
  const Transform pose = tiltedPose(target);
  std::mt19937_64 rng(3);
  const cv::Mat image = renderTarget(camera, target, pose, options, rng);

  std::vector<cv::Point2f> corners;
  std::vector<Eigen::Vector2d> truth;
  for (const auto& p : objectPoints(target)) {
    truth.push_back(project(camera, pose * p));
    // Start 0.4 px away so the refinement has to find the corner in the image.
    corners.emplace_back(static_cast<float>(truth.back().x() + 0.4),
                         static_cast<float>(truth.back().y() - 0.3));
  }
  cv::cornerSubPix(image, corners, cv::Size(7, 7), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  double worst = 0;
  Eigen::Vector2d mean_err(0, 0);
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const Eigen::Vector2d e = Eigen::Vector2d(corners[i].x, corners[i].y) - truth[i];
    mean_err += e / static_cast<double>(corners.size());
    worst = std::max(worst, e.norm());
  }
  // cornerSubPix itself scatters by a few hundredths of a pixel with the sub-pixel phase; a
  // renderer bias would show in the mean.
  EXPECT_LT(worst, 0.05);
  EXPECT_LT(mean_err.norm(), 0.01);
}

TEST(Render, NoiseHasTheRequestedSigma) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  RenderOptions options;
  options.noise_sigma = 3.0;
  options.blur_sigma_px = 0.6;
  // Board behind the camera: a flat background frame, all pixels at one level plus noise.
  const Transform away = makeTransform(geometry::Matrix3::Identity(), Eigen::Vector3d(0, 0, -500));
  std::mt19937_64 rng(11);
  const cv::Mat image = renderTarget(camera, target, away, options, rng);
  cv::Scalar mean;
  cv::Scalar stddev;
  cv::meanStdDev(image, mean, stddev);
  EXPECT_NEAR(mean[0], options.background, 0.05);
  // 8-bit rounding adds 1/12 grey level^2 of variance.
  EXPECT_NEAR(stddev[0], std::sqrt(9.0 + 1.0 / 12), 0.05);
}

TEST(Render, DeterministicForASeedAndAnyThreadCount) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  const Transform pose = tiltedPose(target);
  const RenderOptions options;
  std::mt19937_64 rng_a(42);
  std::mt19937_64 rng_b(42);
  std::mt19937_64 rng_c(43);
  const cv::Mat a = renderTarget(camera, target, pose, options, rng_a);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const cv::Mat b = renderTarget(camera, target, pose, options, rng_b);
  cv::setNumThreads(threads);
  const cv::Mat c = renderTarget(camera, target, pose, options, rng_c);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1), 0.0);
  // The caller's generator advanced by the same amount.
  EXPECT_EQ(rng_a(), rng_b());
}

TEST(Render, LightOnDarkSwapsBoardAndFeature) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  const Transform pose = tiltedPose(target);
  RenderOptions options = exactOptions();
  std::mt19937_64 rng(1);
  const cv::Mat dark = renderTarget(camera, target, pose, options, rng);
  options.light_on_dark = true;
  const cv::Mat light = renderTarget(camera, target, pose, options, rng);
  // Inside the board every pixel mixes board and feature only: the two renders sum to a constant.
  std::vector<cv::Point2f> corners;
  for (const auto& p : objectPoints(target)) {
    const Eigen::Vector2d q = project(camera, pose * p);
    corners.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
  }
  const cv::Rect inside = cv::boundingRect(corners);
  int dark_pixels = 0;
  for (int v = inside.y; v < inside.y + inside.height; ++v) {
    for (int u = inside.x; u < inside.x + inside.width; ++u) {
      const int d = dark.at<std::uint8_t>(v, u);
      const int l = light.at<std::uint8_t>(v, u);
      ASSERT_NEAR(d + l, options.board + options.feature, 1) << u << "," << v;
      if (d == options.feature) ++dark_pixels;
    }
  }
  EXPECT_GT(dark_pixels, 100);
  // Outside the board both show the background.
  EXPECT_EQ(dark.at<std::uint8_t>(2, 2), options.background);
  EXPECT_EQ(light.at<std::uint8_t>(2, 2), options.background);
}

TEST(Render, RayGridInvertsTheProjection) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  const PixelRayGrid grid(camera);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.5, camera.width - 0.5);
  std::uniform_real_distribution<double> v(-0.5, camera.height - 0.5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d pixel(u(rng), v(rng));
    Eigen::Vector2d xy;
    ASSERT_TRUE(grid.ray(pixel.x(), pixel.y(), &xy));
    EXPECT_LT((project(camera, Eigen::Vector3d(xy.x(), xy.y(), 1)) - pixel).norm(), 1e-9);
    EXPECT_LT((xy - undistortPixel(camera, pixel)).norm(), 1e-9);
  }
  // Corners are the rays of (u - 0.5, v - 0.5), in float precision.
  const Eigen::Vector2d c = grid.corner(0, 0).cast<double>();
  EXPECT_LT(
      (project(camera, Eigen::Vector3d(c.x(), c.y(), 1)) - Eigen::Vector2d(-0.5, -0.5)).norm(),
      1e-3);
}

TEST(Render, RejectsAprilTagAndBadOptions) {
  const CameraIntrinsics camera = testing::strongBarrelCamera();
  TargetSpec tags;
  tags.type = TargetType::kAprilTag;
  tags.tags.push_back({});
  tags.tags.back().size_mm = 40;
  std::mt19937_64 rng(1);
  const Transform pose = makeTransform(geometry::Matrix3::Identity(), Eigen::Vector3d(0, 0, 400));
  EXPECT_THROW(renderTarget(camera, tags, pose, RenderOptions{}, rng), std::invalid_argument);
  RenderOptions bad;
  bad.supersampling = 0;
  EXPECT_THROW(renderTarget(camera, circleGrid(TargetType::kCirclesAsymmetric), pose, bad, rng),
               std::invalid_argument);
  TargetSpec flat = circleGrid(TargetType::kCirclesSymmetric);
  flat.diameter_mm = 0;
  EXPECT_THROW(renderTarget(camera, flat, pose, RenderOptions{}, rng), std::invalid_argument);
}

TEST(Render, BoardRectangleHoldsTheFeaturesAndTheMargin) {
  const TargetSpec target = circleGrid(TargetType::kCirclesAsymmetric);
  RenderOptions options;
  options.margin_mm = 5;
  const BoardRectangle r = boardRectangle(target, options);
  // 4 rows x 3 cols asymmetric: x centres 0..100, y centres 0..60; radius 6 + margin 5.
  EXPECT_DOUBLE_EQ(r.x_min, -11);
  EXPECT_DOUBLE_EQ(r.y_min, -11);
  EXPECT_DOUBLE_EQ(r.x_max, 111);
  EXPECT_DOUBLE_EQ(r.y_max, 71);
}

}  // namespace
}  // namespace pickcell::vision
