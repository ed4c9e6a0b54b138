// The calibration file that `pickcell calibrate` writes and `pickcell verify` and the cell read
// (format in README.md, "The calibration file").
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "calibration/covariance.hpp"
#include "calibration/handeye.hpp"
#include "geometry/transform.hpp"
#include "io/json_write.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::calibration {

struct Dataset;  // dataset.hpp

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

/// Where, when and from what a calibration was computed. Empty strings when not known: files
/// written before pickcell recorded them read back without these keys.
struct Provenance {
  std::string created;           ///< UTC, ISO 8601 to the second: "2024-05-17T08:30:00Z"
  std::string pickcell_version;  ///< the pickcell that computed it, e.g. "0.1.0"
  std::string host;              ///< the machine's host name
  /// "fnv1a64:" and 16 hex digits (datasetHash): the same images and poses give the same hash.
  std::string dataset_hash;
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
  /// Total 1-sigma uncertainty of robot_T_camera, 0 if unknown: sqrt of the trace of the
  /// position (mm) and of the rotation (deg) block of its covariance (uncertainty.camera_mm/deg).
  double camera_sigma_mm = 0;
  double camera_sigma_deg = 0;
  /// Per-axis 1-sigma and correlations of the two solved transforms, from the solve; printed in
  /// the summary. Of these the file keeps camera_covariance.sigma only, read back into
  /// camera_axis_sigma; after reading one, available = false.
  LabelledCovariance camera_covariance;
  LabelledCovariance target_covariance;
  /// robot_T_camera's 1-sigma per axis as read from the file (uncertainty.camera_axes_mm and
  /// camera_axes_deg), nullopt for a file without them. Same order, units and axes as
  /// LabelledCovariance::sigma: tx, ty, tz in mm along the axes of the pose's reference frame
  /// (base for base_T_camera, flange for flange_T_camera), then rx, ry, rz in deg, a small
  /// rotation vector applied on the left, about that frame's axes. Writing takes
  /// camera_covariance.sigma when available, else this.
  std::optional<Eigen::Matrix<double, 6, 1>> camera_axis_sigma;
  double solve_seconds = 0;
  int iterations = 0;
  std::string dataset;  ///< the dataset directory it was computed from
  Provenance provenance;
  std::vector<SampleRecord> samples;
};

/// The file's key for robot_T_camera / robot_T_target under `mount`.
std::string_view cameraKey(Mount mount);
std::string_view targetKey(Mount mount);

/// The version of this pickcell build (the project version CMake sets).
std::string_view pickcellVersion();

/// Hash of a dataset: FNV-1a 64 over, per entry in poses.csv order, the image path as written,
/// the image file's FNV-1a 64 and length, and the recorded pose (the 16 numbers, exactly), as
/// "fnv1a64:" + 16 hex digits. Reads every image; throws pickcell::InputError naming
/// poses.csv:line and the image that cannot be read. It tells datasets apart; it is no defence
/// against a crafted collision.
std::string datasetHash(const Dataset& dataset);

/// The provenance of a calibration computed now, on this machine, from `dataset`: the UTC time,
/// pickcellVersion(), the host name ("" when it cannot be had) and datasetHash(). Throws what
/// datasetHash() throws.
Provenance provenanceNow(const Dataset& dataset);

/// One line: "created 2024-05-17T08:30:00Z by pickcell 0.1.0 on cellpc, dataset
/// fnv1a64:0123456789abcdef"; what is not known is said so ("created: unknown (the file
/// predates these fields)").
std::string provenanceText(const Provenance& provenance);

/// The calibration file's document (the calibrate --json output): report::calibrationDocument
/// with the provenance keys (created, pickcell_version, host, dataset_hash) after `mount`;
/// unknown ones are left out.
io::Document calibrationFileDocument(const CalibrationRecord& record);

/// Writes the calibration file atomically. Throws pickcell::InputError if it cannot be written;
/// then no file is created and an existing one is left as it was.
void writeCalibrationFile(const std::filesystem::path& path, const CalibrationRecord& record);

/// Reads a calibration file. Throws pickcell::InputError naming the key and line.
CalibrationRecord readCalibrationFile(const std::filesystem::path& path);

}  // namespace pickcell::calibration
