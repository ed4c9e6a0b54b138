// `file` driver: images from disk, for tests, replays and commissioning.
#pragma once

#include <filesystem>
#include <vector>

#include "camera.hpp"
#include "camera_config.hpp"

namespace pickcell::camera {

class FileCamera : public Camera {
 public:
  /// Throws pickcell::InputError if the path does not exist or a directory holds no image.
  explicit FileCamera(const FileCameraConfig& config);

  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

  /// The images in the order grabs return them (one entry for a single file).
  const std::vector<std::filesystem::path>& sequence() const { return files_; }

 private:
  FileCameraConfig config_;
  std::vector<std::filesystem::path> files_;
  std::size_t next_ = 0;
  cv::Mat single_;  // the decoded single image, loaded once
  std::uint64_t counter_ = 0;
  int width_ = 0;
  int height_ = 0;
};

}  // namespace pickcell::camera
