// Shared scene for the camera tests: a circle-grid target in front of a 512 x 512 camera, and a
// dark-blob finder to locate the rendered circles.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "camera/camera_config.hpp"
#include "geometry/pose_convention.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::camera::testing {

inline vision::CameraIntrinsics testIntrinsics() {
  return pickcell::testing::makeCamera(512, 512, 700, 700, 256.5, 250.0,
                                       {-0.05, 0.01, 0.0005, -0.0003, 0});
}

inline vision::TargetSpec testTarget() {
  return pickcell::testing::makeGrid(vision::TargetType::kCirclesAsymmetric, 4, 5, 20, 10);
}

/// Target centre roughly on the optical axis, tilted, 600 mm away.
inline geometry::Transform testPose(double x_mm = -80, double y_mm = -30, double yaw_deg = 0) {
  geometry::XyzRpy p;
  p.x_mm = x_mm;
  p.y_mm = y_mm;
  p.z_mm = 600;
  p.roll_deg = 12;
  p.pitch_deg = -8;
  p.yaw_deg = yaw_deg;
  return geometry::fromXyzMmRpyDeg(p);
}

inline SimCameraConfig testSimConfig() {
  SimCameraConfig c;
  c.intrinsics = testIntrinsics();
  c.target = testTarget();
  c.camera_T_targets = {testPose()};
  return c;
}

/// Centroids of dark blobs (darker than the background), at least `min_area` pixels.
std::vector<Eigen::Vector2d> darkBlobCentroids(const cv::Mat& grey, int min_area = 10);

/// Largest distance from each projected circle centre to its nearest blob centroid; also checks
/// the count. Returns a negative value if the counts differ.
double worstCentroidError(const cv::Mat& image, const vision::CameraIntrinsics& camera,
                          const vision::TargetSpec& target,
                          const geometry::Transform& camera_T_target);

/// A fresh empty directory under the system temp dir.
std::filesystem::path freshTempDir(const std::string& name);

}  // namespace pickcell::camera::testing
