// The calibration dataset directory (the contract documented in README.md):
//   target.yaml, camera.yaml (optional), poses.csv, dataset.yaml (optional).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calibration/handeye.hpp"
#include "geometry/pose_convention.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace YAML {
class Node;
}

namespace pickcell::calibration {

struct DatasetEntry {
  std::filesystem::path image;        ///< absolute or relative to the working directory
  geometry::Transform base_T_flange;  ///< mm
  int line = 0;                       ///< line in poses.csv (or 0 for other sources), for messages
  std::string image_text;             ///< the image path as written in poses.csv, for reports
};

struct Dataset {
  std::filesystem::path directory;
  vision::TargetSpec target;
  std::optional<vision::CameraIntrinsics> camera;  ///< absent without camera.yaml
  std::string camera_file;         ///< path of camera.yaml (when there is one), for messages
  int camera_calibrated_line = 0;  ///< line of its `calibrated` key, for messages
  Mount mount = Mount::kEyeToHand;
  geometry::PoseConvention pose_format = geometry::PoseConvention::kXyzMmRpyDeg;
  std::vector<DatasetEntry> entries;
  /// Robot noise from dataset.yaml; absent means "use the solver's default / estimate".
  std::optional<double> robot_sigma_mm;
  std::optional<double> robot_sigma_deg;
  std::string poses_file;     ///< path of poses.csv, for messages
  std::string settings_file;  ///< path of dataset.yaml when there is one, for messages
};

/// Reads a dataset directory. Throws pickcell::InputError naming the file, line and key.
Dataset loadDataset(const std::filesystem::path& directory);

/// Parses the text of poses.csv. Image paths are resolved against `image_dir`. `file` feeds
/// messages. Throws pickcell::InputError naming file:line and the column.
std::vector<DatasetEntry> parsePosesCsv(std::string_view text, const std::string& file,
                                        geometry::PoseConvention format,
                                        const std::filesystem::path& image_dir);

/// Whether `mode` may be used with the dataset's camera.yaml: `fixed` takes the intrinsics as
/// they are, so it needs `calibrated: true`; nominal (datasheet) values held fixed give errors of
/// several mm with a good-looking fit. Throws pickcell::InputError naming camera.yaml, the line
/// and the key `calibrated`. Without camera.yaml nothing is checked (see solverOptions).
void checkIntrinsicsMode(const Dataset& dataset, IntrinsicsMode mode);

/// What in the dataset's files to check after calibrate() failed with `status`, naming them:
/// degenerate motion, the poses in poses.csv and their pose_format; no convergence, the mount
/// (a wrong one is the usual cause). Empty for the other statuses.
std::string solverFailureHint(const Dataset& dataset, Status status);

/// File and command-line names: eye_to_hand / eye_in_hand; fixed / refine / estimate.
std::string_view mountName(Mount mount);
std::optional<Mount> parseMount(std::string_view name);
std::string_view intrinsicsModeName(IntrinsicsMode mode);
std::optional<IntrinsicsMode> parseIntrinsicsMode(std::string_view name);

}  // namespace pickcell::calibration
