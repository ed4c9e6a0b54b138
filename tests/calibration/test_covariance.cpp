// The labelled covariance: per-axis sigmas and correlations from the raw covariance, and what
// calibrate() reports with them on simulated cells.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "calibration/covariance.hpp"
#include "calibration/handeye.hpp"
#include "support/handeye_scene.hpp"

namespace pickcell::calibration {
namespace {

using testing::makeScene;
using testing::Scene;
using testing::sceneOptions;

/// A covariance with known sigmas (mm, rad) and one correlation.
PoseCovariance knownCovariance() {
  const Eigen::Matrix<double, 6, 1> sd =
      (Eigen::Matrix<double, 6, 1>() << 0.1, 0.2, 0.5, 1e-4, 2e-4, 5e-4).finished();
  Eigen::Matrix<double, 6, 6> correlation = Eigen::Matrix<double, 6, 6>::Identity();
  correlation(0, 4) = correlation(4, 0) = -0.8;  // tx with ry: lateral shift against tilt
  return sd.asDiagonal() * correlation * sd.asDiagonal();
}

TEST(Covariance, LabelsSigmasInMmAndDegrees) {
  const LabelledCovariance c = labelCovariance(knownCovariance(), "base_T_camera", "base");
  ASSERT_TRUE(c.available);
  EXPECT_EQ(c.transform, "base_T_camera");
  EXPECT_EQ(c.frame, "base");
  EXPECT_EQ(c.labels[2], "tz_mm");
  EXPECT_EQ(c.labels[3], "rx_deg");
  EXPECT_NEAR(c.sigma(0), 0.1, 1e-12);
  EXPECT_NEAR(c.sigma(2), 0.5, 1e-12);
  EXPECT_NEAR(c.sigma(3), geometry::radToDeg(1e-4), 1e-12);
  EXPECT_NEAR(c.sigma(5), geometry::radToDeg(5e-4), 1e-12);
  EXPECT_NEAR(c.correlation(0, 4), -0.8, 1e-12);
  EXPECT_NEAR(c.correlation(4, 0), -0.8, 1e-12);
  EXPECT_NEAR(c.correlation(1, 2), 0.0, 1e-12);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(c.correlation(k, k), 1.0);
  // The sqrt-trace summaries are the root sum of squares of the per-axis sigmas.
  EXPECT_NEAR(translationSigma(knownCovariance()), std::sqrt(0.01 + 0.04 + 0.25), 1e-12);
  EXPECT_NEAR(rotationSigmaRad(knownCovariance()), std::sqrt(1e-8 + 4e-8 + 25e-8), 1e-15);
}

TEST(Covariance, DegenerateInputsStayBounded) {
  PoseCovariance covariance = knownCovariance();
  covariance(1, 1) = 0;  // an axis held exact: no correlations
  covariance(0, 1) = covariance(1, 0) = 0;
  covariance(0, 4) = covariance(4, 0) = -1.01 * 0.1 * 2e-4;  // not positive definite
  const LabelledCovariance c = labelCovariance(covariance, "x_T_y", "x");
  EXPECT_EQ(c.sigma(1), 0.0);
  EXPECT_EQ(c.correlation(1, 1), 1.0);
  EXPECT_EQ(c.correlation(1, 2), 0.0);
  EXPECT_EQ(c.correlation(0, 4), -1.0);
  PoseCovariance broken = knownCovariance();
  broken(2, 2) = std::nan("");
  EXPECT_FALSE(labelCovariance(broken, "x_T_y", "x").available);
  EXPECT_EQ(formatCovariance(labelCovariance(broken, "x_T_y", "x")), "");
}

TEST(Covariance, FormatsATable) {
  const std::string table =
      formatCovariance(labelCovariance(knownCovariance(), "base_T_camera", "base"));
  std::printf("%s", table.c_str());
  EXPECT_NE(table.find("base_T_camera"), std::string::npos);
  EXPECT_NE(table.find("base's axes"), std::string::npos);
  EXPECT_NE(table.find("tz_mm       0.5000"), std::string::npos) << table;
  EXPECT_NE(table.find("-0.800"), std::string::npos) << table;
  // A heading, a column header and six rows.
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 8);
}

void expectConsistent(const LabelledCovariance& c) {
  ASSERT_TRUE(c.available);
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(c.sigma(i), 0.0) << c.labels[static_cast<std::size_t>(i)];
    EXPECT_EQ(c.correlation(i, i), 1.0);
    for (int j = 0; j < 6; ++j) {
      EXPECT_GE(c.correlation(i, j), -1.0);
      EXPECT_LE(c.correlation(i, j), 1.0);
      EXPECT_NEAR(c.correlation(i, j), c.correlation(j, i), 1e-12);
    }
  }
}

double rootSumOfSquares(const LabelledCovariance& c, int first) {
  return std::sqrt(c.sigma.segment<3>(first).squaredNorm());
}

class CalibratedCovariance : public ::testing::TestWithParam<Mount> {};

TEST_P(CalibratedCovariance, AgreesWithTheSummariesAndNamesTheFrames) {
  const Scene scene = makeScene({.mount = GetParam(), .samples = 40, .seed = 12});
  const Result r =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kRefine));
  ASSERT_EQ(r.status, Status::kSuccess) << r.message;
  const bool eye_to_hand = GetParam() == Mount::kEyeToHand;
  EXPECT_EQ(r.camera_covariance.transform, eye_to_hand ? "base_T_camera" : "flange_T_camera");
  EXPECT_EQ(r.camera_covariance.frame, eye_to_hand ? "base" : "flange");
  EXPECT_EQ(r.target_covariance.transform, eye_to_hand ? "flange_T_target" : "base_T_target");
  EXPECT_EQ(r.target_covariance.frame, eye_to_hand ? "flange" : "base");
  expectConsistent(r.camera_covariance);
  expectConsistent(r.target_covariance);
  EXPECT_NEAR(rootSumOfSquares(r.camera_covariance, 0), r.camera_sigma_mm,
              1e-9 * r.camera_sigma_mm);
  EXPECT_NEAR(rootSumOfSquares(r.camera_covariance, 3), r.camera_sigma_deg,
              1e-9 * r.camera_sigma_deg);
  std::printf("%s%s", formatCovariance(r.camera_covariance).c_str(),
              formatCovariance(r.target_covariance).c_str());
}

/// The axis of the camera's parent frame that its viewing direction (nearly) runs along.
Eigen::Index depthAxis(const Result& r) {
  const Eigen::Vector3d view_axis = r.robot_T_camera.linear().col(2);
  Eigen::Index axis = 0;
  view_axis.cwiseAbs().maxCoeff(&axis);
  EXPECT_GT(std::abs(view_axis(axis)), 0.95);
  return axis;
}

TEST_P(CalibratedCovariance, DepthIsTheWeakAxisOnlyWhenTheIntrinsicsAreRefined) {
  // The scenes' cameras look along one axis of their parent frame. With the intrinsics refined,
  // the camera's depth trades against the focal length and is its worst-determined coordinate
  // (the research report's 14.1 mm error was along depth); with calibrated intrinsics it is the
  // best one, and the lateral position (which trades against the camera's tilt) is the weak part.
  // Checked over seeds 1-8 for both mounts: the margins are 20 % and more.
  const Scene scene = makeScene({.mount = GetParam(), .samples = 40, .seed = 12});
  const Result refined =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kRefine));
  const Result fixed =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kFixed));
  ASSERT_EQ(refined.status, Status::kSuccess) << refined.message;
  ASSERT_EQ(fixed.status, Status::kSuccess) << fixed.message;
  Eigen::Index largest = 0;
  refined.camera_covariance.sigma.head<3>().maxCoeff(&largest);
  EXPECT_EQ(largest, depthAxis(refined)) << refined.camera_covariance.sigma.transpose();
  Eigen::Index smallest = 0;
  fixed.camera_covariance.sigma.head<3>().minCoeff(&smallest);
  EXPECT_EQ(smallest, depthAxis(fixed)) << fixed.camera_covariance.sigma.transpose();
}

INSTANTIATE_TEST_SUITE_P(Mounts, CalibratedCovariance,
                         ::testing::Values(Mount::kEyeToHand, Mount::kEyeInHand));

TEST(Covariance, UnavailableAfterAFailedCalibration) {
  Scene scene = makeScene({.mount = Mount::kEyeToHand, .samples = 40, .seed = 12});
  scene.samples.resize(2);  // too few to solve
  const Result r =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kRefine));
  ASSERT_NE(r.status, Status::kSuccess);
  EXPECT_FALSE(r.camera_covariance.available);
  EXPECT_FALSE(r.target_covariance.available);
  EXPECT_EQ(formatCovariance(r.camera_covariance), "");
}

}  // namespace
}  // namespace pickcell::calibration
