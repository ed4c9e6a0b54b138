#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "camera/sim_camera.hpp"
#include "io/errors.hpp"
#include "support/camera_fixtures.hpp"

namespace pickcell::camera {
namespace {

using std::chrono::milliseconds;

TEST(SimCamera, RenderedCirclesAreWhereTheConfiguredPoseProjectsThem) {
  SimCamera camera(testing::testSimConfig());
  const GrabResult r = camera.grab(milliseconds(100));
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_EQ(r.image.type(), CV_8UC1);
  EXPECT_EQ(r.image.cols, 512);
  EXPECT_EQ(r.image.rows, 512);
  const double error = testing::worstCentroidError(r.image, testing::testIntrinsics(),
                                                   testing::testTarget(), testing::testPose());
  ASSERT_GE(error, 0) << "blob count differs from the target's circle count";
  // Blob centroids of 10 mm circles at 600 mm (~12 px across) sit within ~0.05 px of the
  // projected centres (perspective bias and noise); 1 mm of pose error moves them by ~1.2 px.
  EXPECT_LT(error, 0.15);

  ASSERT_TRUE(r.simulated_truth.has_value());
  EXPECT_EQ(r.frame_counter, 1u);
  EXPECT_EQ(r.simulated_truth->pose_index, 0u);
  EXPECT_TRUE(r.simulated_truth->camera_T_target.isApprox(testing::testPose()));
  EXPECT_FALSE(r.simulated_truth->base_T_flange.has_value()) << "a work frame";
}

TEST(SimCamera, PoseListCyclesAndTruthFollowsEachFrame) {
  SimCameraConfig config = testing::testSimConfig();
  config.camera_T_targets = {testing::testPose(-80, -30, 0), testing::testPose(-60, -10, 15)};
  SimCamera camera(config);
  for (int i = 0; i < 4; ++i) {
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok());
    ASSERT_TRUE(r.simulated_truth.has_value());
    const SimulatedTruth truth = *r.simulated_truth;
    EXPECT_EQ(truth.pose_index, static_cast<std::size_t>(i % 2));
    EXPECT_TRUE(truth.camera_T_target.isApprox(config.camera_T_targets[i % 2]));
    const double error = testing::worstCentroidError(r.image, config.intrinsics, config.target,
                                                     truth.camera_T_target);
    EXPECT_GE(error, 0);
    EXPECT_LT(error, 0.15) << "frame " << i;
  }
}

TEST(SimCamera, JitterMovesTheTargetInItsPlaneWithinTheAmplitudeAndTruthMatchesTheImage) {
  SimCameraConfig config = testing::testSimConfig();
  config.jitter = {8.0, 5.0};
  config.seed = 7;
  SimCamera camera(config);
  const geometry::Transform& nominal = config.camera_T_targets.front();
  std::vector<geometry::Transform> seen;
  for (int i = 0; i < 4; ++i) {
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok());
    const geometry::Transform truth = r.simulated_truth->camera_T_target;
    const geometry::Transform nominal_T_target = nominal.inverse() * truth;
    EXPECT_LE(std::abs(nominal_T_target.translation().x()), 8.0 + 1e-9);
    EXPECT_LE(std::abs(nominal_T_target.translation().y()), 8.0 + 1e-9);
    EXPECT_NEAR(nominal_T_target.translation().z(), 0, 1e-9);
    // In-plane: the target's z axis does not move.
    EXPECT_NEAR(nominal_T_target.rotation()(2, 2), 1, 1e-12);
    EXPECT_LE(geometry::rotationAngleDeg(nominal, truth), 5.0 + 1e-9);
    const double error =
        testing::worstCentroidError(r.image, config.intrinsics, config.target, truth);
    EXPECT_GE(error, 0);
    EXPECT_LT(error, 0.15) << "frame " << i;
    seen.push_back(truth);
  }
  EXPECT_GT(geometry::translationDistance(seen[0], seen[1]), 0.01) << "jitter not applied";

  // The same seed replays the same poses.
  SimCamera replay(config);
  EXPECT_TRUE(replay.grab(milliseconds(100)).simulated_truth->camera_T_target.isApprox(seen[0]));
}

TEST(SimCamera, EveryFrameCarriesItsTruth) {
  SimCameraConfig config = testing::testSimConfig();
  config.camera_T_targets = {testing::testPose(-80, -30, 0), testing::testPose(-60, -10, 15)};
  config.jitter = {3.0, 2.0};
  SimCamera camera(config);
  for (int i = 0; i < 3; ++i) {
    const GrabResult r = camera.grab(milliseconds(100));
    ASSERT_TRUE(r.ok()) << r.message;
    ASSERT_TRUE(r.simulated_truth.has_value());
    EXPECT_EQ(r.simulated_truth->pose_index, static_cast<std::size_t>(i % 2));
    EXPECT_EQ(r.frame_counter, static_cast<std::uint64_t>(i + 1));
    EXPECT_LT(testing::worstCentroidError(r.image, config.intrinsics, config.target,
                                          r.simulated_truth->camera_T_target),
              0.15);
  }
}

TEST(SimCamera, IsTheSceneFrameForFrame) {
  SimCameraConfig config = testing::testSimConfig();
  config.camera_T_targets = {testing::testPose(-80, -30, 0), testing::testPose(-60, -10, 15)};
  config.jitter = {5.0, 3.0};
  config.seed = 3;
  SimCamera camera(config);
  sim::SimScene scene(config);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(camera.nextNominalPose().isApprox(scene.nextNominalPose()));
    const GrabResult r = camera.grab(milliseconds(100));
    const sim::SimFrame frame = scene.next();
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(cv::norm(r.image, frame.image, cv::NORM_INF), 0) << "frame " << i;
    EXPECT_EQ(r.simulated_truth->pose_index, frame.pose_index);
    EXPECT_TRUE(r.simulated_truth->camera_T_target.isApprox(frame.camera_T_target));
  }
}

TEST(SimCamera, RenderFailureIsAnErrorStatusWithoutTruth) {
  SimCameraConfig config = testing::testSimConfig();
  config.render.supersampling = 0;  // the renderer refuses it
  SimCamera camera(config);
  const GrabResult r = camera.grab(milliseconds(100));
  EXPECT_EQ(r.status, GrabStatus::kError);
  EXPECT_NE(r.message.find("sim render failed"), std::string::npos) << r.message;
  EXPECT_FALSE(r.simulated_truth.has_value());
}

TEST(SimCamera, BadConfigurationThrowsInputError) {
  SimCameraConfig no_pose = testing::testSimConfig();
  no_pose.camera_T_targets.clear();
  EXPECT_THROW(SimCamera{no_pose}, InputError);
  SimCameraConfig behind = testing::testSimConfig();
  behind.camera_T_targets = {testing::testPose()};
  behind.camera_T_targets[0].translation().z() = -10;
  EXPECT_THROW(SimCamera{behind}, InputError);
  SimCameraConfig no_camera = testing::testSimConfig();
  no_camera.intrinsics = {};
  EXPECT_THROW(SimCamera{no_camera}, InputError);
  SimCameraConfig tags = testing::testSimConfig();
  tags.target.type = vision::TargetType::kAprilTag;
  tags.target.tags = {vision::AprilTagSpec{0, 30, geometry::Transform::Identity()}};
  EXPECT_THROW(SimCamera{tags}, InputError);
}

}  // namespace
}  // namespace pickcell::camera
