// The calibration file that `pickcell calibrate` writes and `pickcell verify` and the cell read
// (format in README.md, "The calibration file").
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "calibration/covariance.hpp"
#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration {

enum class SampleStatus {
  kUsed,      ///< in the solution
  kOutlier,   ///< detected, excluded by the solver
  kRejected,  ///< target not found or ambiguous in the image
};
std::string_view sampleStatusName(SampleStatus status);

struct SampleRecord {
  std::string image;  ///< as written in poses.csv
  SampleStatus status = SampleStatus::kUsed;
  std::string reason;  ///< rejected/outlier: why
  double rms_px = 0;
  double max_px = 0;
  double correction_mm = 0;
  double correction_deg = 0;
  double error_sigma = 0;
};

struct CalibrationRecord {
  Mount mount = Mount::kEyeToHand;
  /// Eye-to-hand: base_T_camera; eye-in-hand: flange_T_camera (mm).
  geometry::Transform robot_T_camera = geometry::Transform::Identity();
  /// Eye-to-hand: flange_T_target; eye-in-hand: base_T_target (mm).
  geometry::Transform robot_T_target = geometry::Transform::Identity();
  vision::CameraIntrinsics camera;
  IntrinsicsMode intrinsics_mode = IntrinsicsMode::kFixed;
  double rms_px = 0;
  int total = 0;
  int detected = 0;
  int used = 0;
  int outliers = 0;
  double robot_sigma_mm = 0;
  double robot_sigma_deg = 0;
  double camera_sigma_mm = 0;  ///< 1-sigma uncertainty of robot_T_camera, 0 if unknown
  double camera_sigma_deg = 0;
  /// Per-axis 1-sigma and correlations of the two solved transforms, from the solve; printed in
  /// the summary, not stored in the file (available = false after reading one).
  LabelledCovariance camera_covariance;
  LabelledCovariance target_covariance;
  double solve_seconds = 0;
  int iterations = 0;
  std::string dataset;  ///< the dataset directory it was computed from
  std::vector<SampleRecord> samples;
};

/// The file's key for robot_T_camera / robot_T_target under `mount`.
std::string_view cameraKey(Mount mount);
std::string_view targetKey(Mount mount);

/// Writes the calibration file atomically. Throws pickcell::InputError if it cannot be written;
/// then no file is created and an existing one is left as it was.
void writeCalibrationFile(const std::filesystem::path& path, const CalibrationRecord& record);

/// Reads a calibration file. Throws pickcell::InputError naming the key and line.
CalibrationRecord readCalibrationFile(const std::filesystem::path& path);

}  // namespace pickcell::calibration
