// A synthetic calibration cell with known truth: target poses sampled in front of the camera,
// the flange poses that realise them, pixel noise on the projections, noise and gross errors on
// the recorded robot poses. Correspondences only (no images): the solver's tests need exact
// control over the noise.
#pragma once

#include <algorithm>
#include <random>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::calibration::testing {

using pickcell::testing::makeCamera;
using pickcell::testing::makeGrid;

using geometry::Transform;

struct SceneConfig {
  Mount mount = Mount::kEyeToHand;
  int samples = 40;
  double pixel_noise = 0.07;      ///< px, 1 sigma per coordinate
  double robot_noise_mm = 0.1;    ///< per axis
  double robot_noise_deg = 0.02;  ///< per axis
  int outliers = 0;               ///< samples whose recorded pose is grossly wrong
  double outlier_mm = 8.0;
  double outlier_deg = 2.0;
  double tilt_deg = 35.0;  ///< max tilt about the camera's x and y axes
  double depth_spread_mm = 150.0;
  bool single_axis = false;  ///< all rotations about one axis (degenerate)
  unsigned seed = 1;
};

struct Scene {
  SceneConfig config;
  vision::CameraIntrinsics camera;  ///< truth
  Transform robot_T_camera;         ///< truth
  Transform robot_T_target;         ///< truth
  std::vector<Eigen::Vector3d> object_points;
  std::vector<Sample> samples;
  std::vector<Transform> true_base_T_flange;
  std::vector<int> outliers;  ///< indices into samples
};

inline vision::TargetSpec sceneTarget() {
  return makeGrid(vision::TargetType::kCirclesAsymmetric, 7, 9, 20, 12);
}

inline vision::CameraIntrinsics trueCamera() {
  return makeCamera(1920, 1200, 2412.0, 2409.5, 968.3, 594.1, {-0.085, 0.14, 0.0006, -0.0004, 0.0},
                    true);
}

/// The datasheet values an integrator would start from: fx off by ~1.5 %, centre at the image
/// centre, no distortion.
inline vision::CameraIntrinsics nominalCamera() {
  return makeCamera(1920, 1200, 2375.0, 2375.0, 960.0, 600.0);
}

/// A rigid transform from a rotation vector (rad) and a translation (mm).
inline Transform fromVectors(const Eigen::Vector3d& w, const Eigen::Vector3d& t) {
  return geometry::makeTransform(geometry::fromRotationVector(w), t);
}

inline Scene makeScene(const SceneConfig& config) {
  using geometry::degToRad;
  Scene scene;
  scene.config = config;
  scene.camera = trueCamera();
  scene.object_points = vision::objectPoints(sceneTarget());
  if (config.mount == Mount::kEyeToHand) {
    // Camera ~1.1 m above the table looking down, slightly tilted; target on the flange.
    scene.robot_T_camera = geometry::makeTransform(
        geometry::rotZ(degToRad(92)) * geometry::rotX(degToRad(172)) * geometry::rotY(degToRad(4)),
        Eigen::Vector3d(650, -120, 1150));
    scene.robot_T_target = geometry::makeTransform(
        geometry::rotZ(degToRad(7)) * geometry::rotX(degToRad(-3)), Eigen::Vector3d(-165, -58, 42));
  } else {
    // Camera on the flange, target on the table.
    scene.robot_T_camera = geometry::makeTransform(
        geometry::rotZ(degToRad(-88)) * geometry::rotX(degToRad(3)), Eigen::Vector3d(35, -62, 95));
    scene.robot_T_target = geometry::makeTransform(
        geometry::rotZ(degToRad(21)) * geometry::rotX(degToRad(180)), Eigen::Vector3d(580, 210, 5));
  }
  std::mt19937 rng(config.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Transform centre_T_target =
      geometry::makeTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-170, -60, 0));
  auto randomDirection = [&] {
    Eigen::Vector3d v(gauss(rng), gauss(rng), gauss(rng));
    return Eigen::Vector3d(v.normalized());
  };
  while (static_cast<int>(scene.samples.size()) < config.samples) {
    const double depth = 1000 + config.depth_spread_mm * unit(rng);
    Eigen::Matrix3d r;
    if (config.single_axis) {
      r = geometry::rotX(degToRad(10)) * geometry::rotZ(degToRad(40 * unit(rng)));
    } else {
      r = geometry::rotX(degToRad(config.tilt_deg * unit(rng))) *
          geometry::rotY(degToRad(config.tilt_deg * unit(rng))) *
          geometry::rotZ(degToRad(30 * unit(rng)));
    }
    const Eigen::Vector3d t(0.18 * depth * unit(rng), 0.1 * depth * unit(rng), depth);
    const Transform camera_T_target = geometry::makeTransform(r, t) * centre_T_target;
    Sample sample;
    bool inside = true;
    for (std::size_t k = 0; k < scene.object_points.size(); ++k) {
      const Eigen::Vector3d p = camera_T_target * scene.object_points[k];
      const Eigen::Vector2d px = vision::project(scene.camera, p);
      if (p.z() < 100 || px.x() < 20 || px.y() < 20 || px.x() > scene.camera.width - 20 ||
          px.y() > scene.camera.height - 20) {
        inside = false;
        break;
      }
      sample.image_points.push_back(px +
                                    config.pixel_noise * Eigen::Vector2d(gauss(rng), gauss(rng)));
      sample.object_indices.push_back(static_cast<int>(k));
    }
    if (!inside) continue;
    const Transform true_base_T_flange =
        config.mount == Mount::kEyeToHand
            ? scene.robot_T_camera * camera_T_target * scene.robot_T_target.inverse()
            : scene.robot_T_target * camera_T_target.inverse() * scene.robot_T_camera.inverse();
    const Eigen::Vector3d noise_w(gauss(rng), gauss(rng), gauss(rng));
    const Eigen::Vector3d noise_t(gauss(rng), gauss(rng), gauss(rng));
    sample.base_T_flange =
        true_base_T_flange *
        fromVectors(degToRad(config.robot_noise_deg) * noise_w, config.robot_noise_mm * noise_t);
    sample.name = "view_" + std::to_string(scene.samples.size());
    scene.true_base_T_flange.push_back(true_base_T_flange);
    scene.samples.push_back(std::move(sample));
  }
  // Spread the gross errors over the sequence.
  for (int k = 0; k < config.outliers; ++k) {
    const int index = (2 * k + 1) * config.samples / (2 * config.outliers);
    auto& sample = scene.samples[static_cast<std::size_t>(index)];
    sample.base_T_flange =
        sample.base_T_flange * fromVectors(degToRad(config.outlier_deg) * randomDirection(),
                                           config.outlier_mm * randomDirection());
    scene.outliers.push_back(index);
  }
  return scene;
}

inline Options sceneOptions(const Scene& scene, IntrinsicsMode mode) {
  Options options;
  options.mount = scene.config.mount;
  options.intrinsics_mode = mode;
  options.initial_intrinsics = mode == IntrinsicsMode::kFixed ? scene.camera : nominalCamera();
  options.robot_sigma_mm = scene.config.robot_noise_mm;
  options.robot_sigma_deg = scene.config.robot_noise_deg;
  options.pixel_sigma = std::max(scene.config.pixel_noise, 0.01);
  return options;
}

struct PoseError {
  double mm = 0;
  double deg = 0;
};

inline PoseError cameraError(const Result& result, const Scene& scene) {
  return {geometry::translationDistance(result.robot_T_camera, scene.robot_T_camera),
          geometry::rotationAngleDeg(result.robot_T_camera, scene.robot_T_camera)};
}

inline std::vector<int> flaggedOutliers(const Result& result) {
  std::vector<int> flagged;
  for (std::size_t i = 0; i < result.samples.size(); ++i) {
    if (result.samples[i].outlier) flagged.push_back(static_cast<int>(i));
  }
  return flagged;
}

}  // namespace pickcell::calibration::testing
