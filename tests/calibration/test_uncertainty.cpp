// Is the reported uncertainty honest on rendered images? Circle grids seen under perspective put
// each detected centre off the projected centre; unless the solver models it
// (Options::circle_radius_mm), the camera's depth comes out biased by several sigmas. The
// coverage over many seeds is pickcell-bench-uncertainty's job; this is one seed of each kind.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "sim/synth_cell.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"

namespace pickcell::calibration {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;

// An eye-in-hand cell close to a board of large circles (where the shift is largest), unlike
// the tuning scene of the defaults.
sim::SceneConfig closeEyeInHand() {
  sim::SceneConfig config;
  config.seed = 901;
  config.mount = geometry::Mount::kEyeInHand;
  config.calibration_samples = 30;
  config.validation_samples = 1;
  sim::setImageSize(config, 1440, 1080);
  config.target = {};
  config.target.type = vision::TargetType::kCirclesSymmetric;
  config.target.rows = 7;
  config.target.cols = 9;
  config.target.spacing_mm = 25;
  config.target.diameter_mm = 14;
  config.working_distance_mm = 600;
  config.max_rotation_deg = 25;
  config.robot_noise_mm = 0.08;
  config.outliers = 0;
  return config;
}

std::vector<Sample> renderedSamples(const sim::SyntheticCell& cell) {
  const std::vector<vision::Detection> detections = sim::renderAndDetect(
      sim::CellRenderer(cell), cell.calibration, cell.config.target, 2);
  std::vector<Sample> samples;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    if (!detections[i].found) continue;
    samples.push_back({cell.calibration[i].image, cell.calibration[i].base_T_flange_recorded,
                       detections[i].image_points, detections[i].object_indices});
  }
  return samples;
}

// Error in sigmas per axis (covariance.hpp's axes: translation, then the left rotation vector).
Vector6 errorInSigmas(const Result& r, const geometry::Transform& truth) {
  Vector6 e;
  e.head<3>() = truth.translation() - r.robot_T_camera.translation();
  const Eigen::Vector3d w =
      geometry::rotationVector(truth.linear() * r.robot_T_camera.linear().transpose());
  for (int k = 0; k < 3; ++k) e(3 + k) = geometry::radToDeg(w(k));
  return e.cwiseQuotient(r.camera_covariance.sigma);
}

TEST(Uncertainty, CircleModelMakesTheReportedSigmaCoverTheError) {
  const sim::SyntheticCell cell = sim::generateCell(closeEyeInHand());
  const std::vector<Sample> samples = renderedSamples(cell);
  ASSERT_GE(samples.size(), 28u);
  Options options;
  options.mount = geometry::Mount::kEyeInHand;
  options.initial_intrinsics = cell.config.nominal_camera;
  options.threads = 2;
  const auto object_points = vision::objectPoints(cell.config.target);
  const Result plain = calibrate(object_points, samples, options);
  options.circle_radius_mm = vision::featureRadiusMm(cell.config.target);
  const Result modelled = calibrate(object_points, samples, options);
  ASSERT_EQ(plain.status, Status::kSuccess) << plain.message;
  ASSERT_EQ(modelled.status, Status::kSuccess) << modelled.message;
  ASSERT_TRUE(plain.camera_covariance.available && modelled.camera_covariance.available);
  const Vector6 z_plain = errorInSigmas(plain, cell.robot_T_camera);
  const Vector6 z_modelled = errorInSigmas(modelled, cell.robot_T_camera);
  std::printf("[ report ] flange_T_camera error / sigma (tx ty tz rx ry rz)\n"
              "           plain        %s\n           circle model %s\n",
              ::testing::PrintToString(z_plain.transpose().eval()).c_str(),
              ::testing::PrintToString(z_modelled.transpose().eval()).c_str());
  // Without the model the depth (flange z, near the optical axis) is off by several sigmas.
  EXPECT_GT(std::abs(z_plain(2)), 3.0);
  for (int k = 0; k < 6; ++k) EXPECT_LT(std::abs(z_modelled(k)), 3.0) << "axis " << k;
  EXPECT_LT(geometry::translationDistance(modelled.robot_T_camera, cell.robot_T_camera),
            geometry::translationDistance(plain.robot_T_camera, cell.robot_T_camera));
}

TEST(Uncertainty, ANegativeCircleRadiusIsRefused) {
  Options options;
  options.initial_intrinsics = sim::defaultNominalCamera();
  options.circle_radius_mm = -1;
  const Result r = calibrate({}, {}, options);
  EXPECT_EQ(r.status, Status::kInitialisationFailed);
  EXPECT_NE(r.message.find("circle_radius_mm"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace pickcell::calibration
