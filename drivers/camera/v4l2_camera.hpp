// `v4l2` driver: UVC and other V4L2 cameras through ViSP's vpV4l2Grabber. ViSP types stay in the
// .cpp (compiled as C++17, see CMakeLists.txt).
#pragma once

#include <memory>

#include "camera.hpp"
#include "camera_config.hpp"

namespace pickcell::camera {

class V4l2Camera : public Camera {
 public:
  /// Opens the device. Throws CameraError naming the device when it is missing or refuses the
  /// format.
  explicit V4l2Camera(const V4l2CameraConfig& config);
  ~V4l2Camera() override;

  /// Returns the first frame whose capture timestamp is not older than the call (skipping frames
  /// queued in the ring buffers). vpV4l2Grabber blocks without timeout, so `timeout` is only
  /// checked between frames.
  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickcell::camera
