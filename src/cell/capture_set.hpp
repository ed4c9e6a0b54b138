// The capture set: the (image, flange pose) pairs that capture_sample records, kept as a dataset
// directory in the documented format (README, "The dataset"), so `pickcell calibrate DIR` reads
// it as it is:
//   target.yaml, camera.yaml, dataset.yaml, poses.csv, images/0001.png ...
//
// Crash safety: each image is written completely (temporary file, fsync, rename, fsync of the
// directory) before poses.csv is replaced, atomically in the same way, by a version with the new
// row. A crash at any moment leaves a valid dataset: never a row without its image (an image
// without a row is ignored, and overwritten by the next capture of that number).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::cell {

class CaptureSet {
 public:
  /// Opens the capture set at `directory`, creating it (and its description files) when it does
  /// not exist; an existing one is read back (poses.csv) so captures continue after a restart.
  /// An existing set of another board or lens (target.yaml, camera.yaml differ) is archived as
  /// archive() does and a new one started (archivedAtOpen() names it). Throws
  /// pickcell::InputError when it cannot be created or read.
  CaptureSet(std::filesystem::path directory, vision::TargetSpec target,
             vision::CameraIntrinsics camera);

  const std::filesystem::path& directory() const { return directory_; }
  /// Where the constructor archived a set of another board or lens; empty if it did not.
  const std::filesystem::path& archivedAtOpen() const { return archived_at_open_; }
  std::size_t size() const { return poses_.size(); }
  /// The recorded flange poses, in capture order (mm).
  const std::vector<geometry::Transform>& poses() const { return poses_; }
  /// True when a recorded pose is within 0.001 mm and 0.001 deg of `base_T_flange`.
  bool contains(const geometry::Transform& base_T_flange) const;

  /// Adds one sample (8-bit grey image, PNG). Throws pickcell::InputError when a file cannot be
  /// written; the set is then as it was.
  void append(const cv::Mat& image, const geometry::Transform& base_T_flange);

  /// Renames the directory to `<directory>-<UTC time>` (kept, never deleted) and starts a new,
  /// empty set at `directory`. Returns the new name of the old set; empty (and nothing done)
  /// when the set has no samples. Throws pickcell::InputError; the old set is then kept as it
  /// was.
  std::filesystem::path archive();

 private:
  void create();
  void load();
  std::string posesText() const;
  std::string cameraYaml() const;

  std::filesystem::path directory_;
  vision::TargetSpec target_;
  vision::CameraIntrinsics camera_;
  std::vector<geometry::Transform> poses_;
  std::vector<std::string> images_;  ///< per pose, as written in poses.csv
  std::filesystem::path archived_at_open_;
};

}  // namespace pickcell::cell
