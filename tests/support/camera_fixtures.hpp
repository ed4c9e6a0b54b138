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

namespace pickcell::camera::testing {

inline vision::CameraIntrinsics testIntrinsics() {
  vision::CameraIntrinsics k;
  k.width = 512;
  k.height = 512;
  k.fx = 700;
  k.fy = 700;
  k.cx = 256.5;
  k.cy = 250.0;
  k.distortion = {-0.05, 0.01, 0.0005, -0.0003, 0};
  return k;
}

inline vision::TargetSpec testTarget() {
  vision::TargetSpec t;
  t.type = vision::TargetType::kCirclesAsymmetric;
  t.rows = 4;
  t.cols = 5;
  t.spacing_mm = 20;
  t.diameter_mm = 10;
  return t;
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
