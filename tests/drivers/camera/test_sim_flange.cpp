// The sim camera's board on the flange (commissioning on a simulated robot cell): real renders,
// real detection and PnP against the truth of each frame.
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "camera/reconnecting_camera.hpp"
#include "camera/sim_camera.hpp"
#include "io/errors.hpp"
#include "support/camera_fixtures.hpp"
#include "support/test_scenes.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace pickcell::camera {
namespace {

using std::chrono::milliseconds;

// The test camera looking straight down from 900 mm above the base, and OpenCV's 4 x 11
// asymmetric circle board (no symmetry, so its point order is never ambiguous) 100 mm out along
// the flange's z axis.
SimCameraConfig flangeConfig(sim::SimRobotNoise noise = {}, sim::SimGrossOutliers outliers = {}) {
  SimCameraConfig config = testing::testSimConfig();
  config.base_T_camera = geometry::fromXyzMmRpyDeg({100, 0, 900, 180, 0, 0});
  sim::SimFlangeTarget flange;
  flange.target = pickcell::testing::asymmetricGrid();
  flange.flange_T_target = geometry::fromXyzMmRpyDeg({10, -20, 100, 0, 0, 90});
  flange.robot_noise = noise;
  flange.gross_outliers = outliers;
  flange.seed = 5;
  config.flange_target = flange;
  return config;
}

// Board poses 400 mm from the camera, tilted, filling most of the 512 x 512 image.
geometry::Transform boardInCamera(int i) {
  geometry::Transform camera_T_target =
      testing::testPose(-50 + 3 * (i % 7), -75 + 2 * (i % 5), -10 + 3 * (i % 7));
  camera_T_target.translation().z() = 400;
  return camera_T_target;
}

// The flange pose a perfect robot reports when the board is at camera_T_target.
geometry::Transform flangeFor(const SimCameraConfig& config,
                              const geometry::Transform& camera_T_target) {
  return *config.base_T_camera * camera_T_target * config.flange_target->flange_T_target.inverse();
}

// The robot's error of a flange frame: D in base_T_flange_true = base_T_flange_recorded * D.
geometry::Transform robotError(const geometry::Transform& base_T_flange_recorded,
                               const GrabResult& r) {
  return base_T_flange_recorded.inverse() * *r.simulated_truth->base_T_flange;
}

struct PoseError {
  double mm = 0;
  double deg = 0;
};

// PnP on the detected board against the frame's truth; nullopt when the board is not found.
std::optional<PoseError> pnpError(const SimCameraConfig& config, const GrabResult& r) {
  const vision::TargetSpec& board = config.flange_target->target;
  const vision::Detection detection = vision::detectTarget(r.image, board);
  if (!detection.found) return std::nullopt;
  const vision::PnpResult pnp =
      vision::estimatePose(config.intrinsics, vision::objectPoints(board), detection);
  if (!pnp.ok) return std::nullopt;
  const geometry::Transform& truth = r.simulated_truth->camera_T_target;
  return PoseError{geometry::translationDistance(pnp.camera_T_target, truth),
                   geometry::rotationAngleDeg(pnp.camera_T_target, truth)};
}

double sampleStd(const std::vector<double>& values) {
  double mean = 0;
  for (double v : values) mean += v / static_cast<double>(values.size());
  double sum2 = 0;
  for (double v : values) sum2 += (v - mean) * (v - mean);
  return std::sqrt(sum2 / static_cast<double>(values.size() - 1));
}

TEST(SimFlangeTarget, ShowsTheBoardWhereThePerfectRobotPutItAndPnpFindsIt) {
  const SimCameraConfig config = flangeConfig();
  SimCamera camera(config);
  PoseError worst;
  for (int i = 0; i < 8; ++i) {
    const geometry::Transform base_T_flange = flangeFor(config, boardInCamera(i));
    camera.setFlangePose(base_T_flange);
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_TRUE(r.simulated_truth.has_value());
    ASSERT_TRUE(r.simulated_truth->base_T_flange.has_value()) << "a flange frame";
    EXPECT_EQ(r.simulated_truth->pose_index, static_cast<std::size_t>(i)) << "capture counter";
    EXPECT_TRUE(r.simulated_truth->base_T_flange->isApprox(base_T_flange, 1e-12));
    EXPECT_TRUE(r.simulated_truth->camera_T_target.isApprox(boardInCamera(i), 1e-9));
    const std::optional<PoseError> error = pnpError(config, r);
    ASSERT_TRUE(error.has_value()) << "frame " << i << ": board not found";
    worst = {std::max(worst.mm, error->mm), std::max(worst.deg, error->deg)};
  }
  std::printf("[ measured ] flange board, 512 px at 400 mm: worst PnP error %.4f mm %.5f deg\n",
              worst.mm, worst.deg);
  EXPECT_LT(worst.mm, 0.05);
  EXPECT_LT(worst.deg, 0.01);
}

TEST(SimFlangeTarget, RobotNoiseHasTheConfiguredSigmaAndTheImageFollowsTheTrueFlange) {
  const sim::SimRobotNoise noise{0.05, 0.01};
  const SimCameraConfig config = flangeConfig(noise);
  SimCamera camera(config);
  std::vector<std::vector<double>> axes(6);  // x, y, z (mm), rotation vector x, y, z (deg)
  PoseError worst;
  for (int i = 0; i < 50; ++i) {
    const geometry::Transform base_T_flange = flangeFor(config, boardInCamera(i));
    camera.setFlangePose(base_T_flange);
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok()) << r.message;
    const geometry::Transform d = robotError(base_T_flange, r);
    const geometry::Vector3 rotation_deg =
        geometry::rotationVector(d.linear()) * 180 / geometry::kPi;
    for (int k = 0; k < 3; ++k) {
      axes[static_cast<std::size_t>(k)].push_back(d.translation()[k]);
      axes[static_cast<std::size_t>(k + 3)].push_back(rotation_deg[k]);
    }
    // The board is where the noisy flange put it.
    EXPECT_TRUE(r.simulated_truth->camera_T_target.isApprox(
        config.base_T_camera->inverse() * *r.simulated_truth->base_T_flange *
            config.flange_target->flange_T_target,
        1e-9));
    if (i % 10 == 0) {
      const std::optional<PoseError> error = pnpError(config, r);
      ASSERT_TRUE(error.has_value()) << "frame " << i;
      worst = {std::max(worst.mm, error->mm), std::max(worst.deg, error->deg)};
    }
  }
  std::printf(
      "[ measured ] robot noise sigma 0.05 mm 0.01 deg, 50 frames: std x %.4f y %.4f "
      "z %.4f mm, rx %.5f ry %.5f rz %.5f deg; PnP vs truth %.4f mm %.5f deg\n",
      sampleStd(axes[0]), sampleStd(axes[1]), sampleStd(axes[2]), sampleStd(axes[3]),
      sampleStd(axes[4]), sampleStd(axes[5]), worst.mm, worst.deg);
  for (std::size_t k = 0; k < 6; ++k) {
    const double sigma = k < 3 ? noise.mm : noise.deg;
    EXPECT_NEAR(sampleStd(axes[k]), sigma, 0.3 * sigma) << "axis " << k;
  }
  EXPECT_LT(worst.mm, 0.05);
  EXPECT_LT(worst.deg, 0.01);
}

TEST(SimFlangeTarget, GrossOutliersComeAtTheConfiguredPeriodWithTheConfiguredSize) {
  const SimCameraConfig config = flangeConfig({0.05, 0.01}, {17, 5.0, 1.0});
  SimCamera camera(config);
  std::vector<std::size_t> outliers;
  for (int i = 0; i < 51; ++i) {
    const geometry::Transform base_T_flange = flangeFor(config, boardInCamera(i));
    camera.setFlangePose(base_T_flange);
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok()) << r.message;
    const geometry::Transform d = robotError(base_T_flange, r);
    const double mm = d.translation().norm();
    const double deg = geometry::rotationAngleDeg(d, geometry::Transform::Identity());
    if (mm < 1.0) {
      EXPECT_LT(deg, 0.1) << "frame " << i;
      continue;
    }
    outliers.push_back(r.simulated_truth->pose_index);
    EXPECT_NEAR(mm, 5.0, 1e-9);
    EXPECT_NEAR(deg, 1.0, 1e-9);
    // The image shows the true board, millimetres away from where the recorded pose puts it.
    const std::optional<PoseError> error = pnpError(config, r);
    ASSERT_TRUE(error.has_value()) << "outlier frame " << i;
    EXPECT_LT(error->mm, 0.05);
    EXPECT_LT(error->deg, 0.01);
    EXPECT_GT(geometry::translationDistance(r.simulated_truth->camera_T_target, boardInCamera(i)),
              3.0);
    std::printf(
        "[ measured ] outlier frame %zu: %.3f mm %.4f deg robot error, PnP vs truth %.4f "
        "mm %.5f deg\n",
        r.simulated_truth->pose_index, mm, deg, error->mm, error->deg);
  }
  // The 17th, 34th and 51st flange frames (pose_index counts from 0).
  EXPECT_EQ(outliers, (std::vector<std::size_t>{16, 33, 50}));
}

TEST(SimFlangeTarget, WorkFramesKeepTheirOrderAndImagesWhateverFlangeFramesComeBetween) {
  SimCameraConfig config = flangeConfig({0.05, 0.01});
  config.camera_T_targets = {testing::testPose(-80, -30, 0), testing::testPose(-60, -10, 15),
                             testing::testPose(-90, -40, -10)};
  config.jitter = {3.0, 2.0};
  SimCamera plain(config);  // work frames only
  SimCamera mixed(config);
  const std::vector<bool> flange_frames = {false, true, true, false, true, false, false, true};
  std::size_t work = 0;
  std::size_t captures = 0;
  for (std::size_t i = 0; i < flange_frames.size(); ++i) {
    mixed.setFlangePose(flange_frames[i] ? std::optional(flangeFor(config, boardInCamera(0)))
                                         : std::nullopt);
    const GrabResult r = mixed.grab(milliseconds(100));
    ASSERT_TRUE(r.ok()) << r.message;
    if (flange_frames[i]) {
      EXPECT_TRUE(r.simulated_truth->base_T_flange.has_value());
      EXPECT_EQ(r.simulated_truth->pose_index, captures++);
      continue;
    }
    const GrabResult expected = plain.grab(milliseconds(100));
    EXPECT_FALSE(r.simulated_truth->base_T_flange.has_value()) << "frame " << i;
    EXPECT_EQ(r.simulated_truth->pose_index, work++ % 3) << "frame " << i;
    EXPECT_EQ(r.simulated_truth->pose_index, expected.simulated_truth->pose_index);
    EXPECT_TRUE(r.simulated_truth->camera_T_target.isApprox(
        expected.simulated_truth->camera_T_target, 1e-12));
    EXPECT_EQ(cv::norm(r.image, expected.image, cv::NORM_INF), 0) << "frame " << i;
    EXPECT_LT(testing::worstCentroidError(r.image, config.intrinsics, config.target,
                                          r.simulated_truth->camera_T_target),
              0.15)
        << "the work target, frame " << i;
  }
  EXPECT_EQ(work, 4u);
  EXPECT_EQ(mixed.grab(milliseconds(100)).frame_counter, flange_frames.size() + 1)
      << "frame_counter counts both kinds";
}

TEST(SimFlangeTarget, ABoardPartlyOutsideTheImageOrBehindTheCameraRendersWithoutError) {
  const SimCameraConfig config = flangeConfig();
  SimCamera camera(config);
  geometry::Transform half_out = boardInCamera(0);
  half_out.translation().x() = 120;  // the board's far half beyond the image's right edge
  camera.setFlangePose(flangeFor(config, half_out));
  GrabResult r = camera.grab(milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.image.cols, 512);
  EXPECT_EQ(r.image.rows, 512);
  const int board_pixels = cv::countNonZero(r.image > 150);
  EXPECT_GT(board_pixels, 10000) << "part of the board is in view";
  EXPECT_FALSE(vision::detectTarget(r.image, config.flange_target->target).found);

  geometry::Transform behind = boardInCamera(0);
  behind.translation().z() = -400;
  camera.setFlangePose(flangeFor(config, behind));
  r = camera.grab(milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(cv::countNonZero(r.image > 150), 0) << "nothing of the board is in view";
}

TEST(SimFlangeTarget, AFlangePoseTheSceneCannotShowIsAnErrorStatus) {
  SimCamera no_board(testing::testSimConfig());
  no_board.setFlangePose(geometry::fromXyzMmRpyDeg({100, 0, 500, 0, 0, 0}));
  GrabResult r = no_board.grab(milliseconds(100));
  EXPECT_EQ(r.status, GrabStatus::kError);
  EXPECT_NE(r.message.find("flange_target"), std::string::npos) << r.message;
  EXPECT_FALSE(r.simulated_truth.has_value());
  no_board.setFlangePose(std::nullopt);
  EXPECT_TRUE(no_board.grab(milliseconds(100)).ok()) << "back to the work piece";

  SimCamera camera(flangeConfig());
  geometry::Transform nan_pose = geometry::Transform::Identity();
  nan_pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
  camera.setFlangePose(nan_pose);
  r = camera.grab(milliseconds(100));
  EXPECT_EQ(r.status, GrabStatus::kError);
  EXPECT_NE(r.message.find("not finite"), std::string::npos) << r.message;
}

TEST(SimFlangeTarget, BadFlangeConfigurationThrowsInputErrorNamingTheKey) {
  const auto keyOf = [](const SimCameraConfig& config) {
    try {
      SimCamera camera(config);
    } catch (const InputError& e) {
      return e.key();
    }
    return std::string("no error");
  };
  SimCameraConfig no_camera_pose = flangeConfig();
  no_camera_pose.base_T_camera.reset();
  EXPECT_EQ(keyOf(no_camera_pose), "sim.base_T_camera");
  SimCameraConfig tags = flangeConfig();
  tags.flange_target->target.type = vision::TargetType::kAprilTag;
  EXPECT_EQ(keyOf(tags), "sim.flange_target.target");
  EXPECT_EQ(keyOf(flangeConfig({-0.1, 0})), "sim.flange_target.robot_noise");
  EXPECT_EQ(keyOf(flangeConfig({}, {-1, 5, 0})), "sim.flange_target.gross_outliers");
  EXPECT_EQ(keyOf(flangeConfig({0.05, 0.01}, {17, 5, 1})), "no error");
}

TEST(SimFlangeTarget, ReconnectingCameraPassesTheFlangePoseToTheSimCamera) {
  const SimCameraConfig config = flangeConfig();
  ReconnectingCamera camera([&config] { return std::make_unique<SimCamera>(config); },
                            ReconnectPolicy{});
  const geometry::Transform base_T_flange = flangeFor(config, boardInCamera(0));
  camera.setFlangePose(base_T_flange);
  const GrabResult r = camera.grab(milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(r.simulated_truth->base_T_flange.has_value());
  EXPECT_TRUE(r.simulated_truth->base_T_flange->isApprox(base_T_flange, 1e-12));
  camera.setFlangePose(std::nullopt);
  EXPECT_FALSE(camera.grab(milliseconds(100)).simulated_truth->base_T_flange.has_value());
}

}  // namespace
}  // namespace pickcell::camera
