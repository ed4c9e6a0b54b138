// The calibration dataset directory (the contract documented in README.md):
//   target.yaml, camera.yaml (optional), poses.csv, dataset.yaml (optional).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/pose_convention.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::calibration {

struct DatasetEntry {
  std::filesystem::path image;       ///< absolute or relative to the working directory
  geometry::Transform base_T_flange; ///< mm
  int line = 0;                      ///< line in poses.csv (or 0 for other sources), for messages
};

struct Dataset {
  std::filesystem::path directory;
  vision::TargetSpec target;
  std::optional<vision::CameraIntrinsics> camera;  ///< absent without camera.yaml
  Mount mount = Mount::kEyeToHand;
  geometry::PoseConvention pose_format = geometry::PoseConvention::kXyzMmRpyDeg;
  std::vector<DatasetEntry> entries;
};

/// Reads a dataset directory. Throws pickcell::InputError naming the file, line and key.
Dataset loadDataset(const std::filesystem::path& directory);

/// Reads camera.yaml-style intrinsics. Throws pickcell::InputError.
vision::CameraIntrinsics loadCameraFile(const std::filesystem::path& path);

}  // namespace pickcell::calibration
