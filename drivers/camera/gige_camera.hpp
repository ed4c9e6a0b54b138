// `gige` driver: GigE Vision and USB3 Vision cameras through Aravis 0.8. Aravis types stay in the
// .cpp so users of this header need no Aravis headers.
#pragma once

#include <memory>

#include "camera.hpp"
#include "camera_config.hpp"

namespace pickcell::camera {

/// Counters for diagnostics and tests.
struct GigeStatistics {
  std::uint64_t triggers = 0;              ///< software triggers sent
  std::uint64_t stale_discarded = 0;       ///< buffers dropped because they predate the grab
  std::uint64_t incomplete_discarded = 0;  ///< buffers dropped with a non-success status
};

class GigeCamera : public Camera {
 public:
  /// Opens and configures the camera and starts acquisition. Throws CameraError (no camera,
  /// feature refused) or pickcell::InputError (bad configuration value).
  explicit GigeCamera(const GigeCameraConfig& config);
  ~GigeCamera() override;

  /// Software trigger mode: drops queued buffers, triggers, and returns the first complete frame
  /// that reached the host after the trigger. Free-run: the first frame after the call.
  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;
  GigeStatistics statistics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickcell::camera
