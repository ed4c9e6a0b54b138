// The camera interface of pickcelld: one grab call that never throws, behind which each driver
// (file, sim, gige, v4l2) and the test fake (ScriptedCamera) sit.
//
// A Camera is used from one thread at a time (the pick cycle's); drivers do not lock.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"

namespace pickcell::camera {

enum class GrabStatus {
  kOk,            ///< `image` holds a fresh frame
  kTimeout,       ///< no frame within the timeout; the camera is still there
  kDisconnected,  ///< the camera is gone (unplugged, powered off, network lost)
  kError,         ///< anything else (unreadable file, incomplete frame, bad pixel format)
};

/// "ok", "timeout", "disconnected", "error".
std::string_view grabStatusName(GrabStatus status);

/// What a simulated frame really shows, so results can be compared with the scene. Two kinds of
/// frame: of the work piece (Camera::setFlangePose(nullopt)) and of the board on the flange.
struct SimulatedTruth {
  /// Work frame: which nominal pose (the `sim` section's camera_T_targets index). Flange frame:
  /// the flange frame's number, 0 for the first; the two kinds are counted separately, so the
  /// work poses keep their order whatever flange frames come between.
  std::size_t pose_index = 0;
  /// The target in the camera (mm): the work piece with jitter, or the flange board where the
  /// robot really put it.
  geometry::Transform camera_T_target = geometry::Transform::Identity();
  /// Flange frames only: where the flange really was (mm, base frame), i.e. the pose given to
  /// setFlangePose times the simulated robot's error; nullopt for work frames.
  std::optional<geometry::Transform> base_T_flange;
};

struct GrabResult {
  GrabStatus status = GrabStatus::kError;
  std::string message;  ///< why, when status != kOk (names the file, device or feature)
  cv::Mat image;        ///< CV_8UC1, owned by the result (never aliases a driver buffer)
  /// When the frame was taken (driver's best estimate: exposure, arrival or grab call), on the
  /// host's monotonic clock, comparable with std::chrono::steady_clock::now().
  std::chrono::steady_clock::time_point timestamp{};
  /// 1 for the first frame a Camera object delivers, +1 for each later one; counts only kOk.
  std::uint64_t frame_counter = 0;
  /// The device's own frame number (GigE Vision block id), 0 if none (file, sim, v4l2).
  std::uint64_t device_frame_id = 0;
  /// The scene's truth of this frame: set by the `sim` driver (and passed on by wrappers such as
  /// ReconnectingCamera), nullopt from real cameras and when status != kOk.
  std::optional<SimulatedTruth> simulated_truth;

  bool ok() const { return status == GrabStatus::kOk; }
};

struct CameraInfo {
  std::string driver;  ///< "file", "sim", "gige", "v4l2", "scripted"
  std::string device;  ///< path, device id or "sim"
  std::string model;   ///< vendor and model when the device reports them
  int width = 0;       ///< image size of the frames (0 if not known before a grab)
  int height = 0;
  std::string pixel_format;  ///< as configured on the device, e.g. "Mono8"
  double exposure_us = 0;    ///< read back from the device; 0 if not applicable
  /// The frames are a fixed sequence (the file camera's images): every grab uses one up, so
  /// nothing may grab just to test the device (a replay would silently skip an image).
  bool finite_sequence = false;
};

/// A device that cannot be opened or configured (not found, feature refused). Thrown only at
/// setup (construction), never by grab(). Bad configuration values are pickcell::InputError.
class CameraError : public std::runtime_error {
 public:
  CameraError(std::string driver, std::string device, const std::string& reason)
      : std::runtime_error(driver + " camera '" + device + "': " + reason),
        driver_(std::move(driver)),
        device_(std::move(device)) {}
  const std::string& driver() const { return driver_; }
  const std::string& device() const { return device_; }

 private:
  std::string driver_;
  std::string device_;
};

class Camera {
 public:
  Camera() = default;
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;
  virtual ~Camera();

  /// Takes one frame: triggers where the device supports it and returns a frame exposed after
  /// the call, never an older buffered one. Waits at most about `timeout`. Never throws.
  virtual GrabResult grab(std::chrono::milliseconds timeout) = 0;

  virtual CameraInfo info() const = 0;

  /// Where the robot says its flange is while the next frames are taken, for the frames whose
  /// purpose is the board on the flange (commissioning: capture_sample, check_pose); nullopt for
  /// frames of the work piece (picks, teach_grasp). Only a simulated robot cell uses it: every
  /// real driver ignores it (default no-op). Millimetres, base frame.
  virtual void setFlangePose(const std::optional<geometry::Transform>& /*base_T_flange*/) {}
};

}  // namespace pickcell::camera
