// Camera configuration: which driver and its keys, each with a default, and the factory.
//
// YAML form (the `camera:` section of the daemon's configuration):
//   driver: gige            # file | sim | gige | v4l2
//   gige: { id: "", exposure_us: 8000 }   # only the section of the chosen driver is allowed
//   reconnect: { initial_backoff_ms: 250 } # gige and v4l2
// Keys and defaults are listed on the structs below and in the README.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "geometry/transform.hpp"
#include "sim/sim_scene.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace YAML {
class Node;
}

namespace pickcell::camera {

class Camera;

enum class DriverKind { kFile, kSim, kGige, kV4l2 };
std::string_view driverName(DriverKind kind);
std::optional<DriverKind> parseDriverKind(std::string_view name);

/// `file`: replays images from disk.
struct FileCameraConfig {
  /// One image (the same frame on every grab) or a directory (its images in name order, one per
  /// grab). Required. Images: .png .jpg .jpeg .bmp .tif .tiff .pgm .ppm (case-insensitive).
  std::filesystem::path path;
  bool loop = true;  ///< directory only: wrap around after the last image (else: error status)
};

/// Per-grab random displacement of the target in its own plane (sim::SimJitter: x and y within
/// +-translation_mm, rotation about the target's z axis within +-rotation_deg). YAML:
/// `jitter: {translation_mm, rotation_deg}`, both >= 0, default none.
using SimJitter = sim::SimJitter;

/// `sim`: renders the target through sim::SimScene, with known truth; the configuration is the
/// scene's (sim::SimSceneConfig). YAML keys of the `sim` section:
///   intrinsics        `camera` (inline camera.yaml keys) or `camera_file`; required
///   target            `target` (inline target.yaml keys) or `target_file`; required
///   camera_T_targets  nominal poses of the target in the camera (mm), used in turn, one per grab
///                     (wrapping): `camera_T_target` (one pose) or `camera_T_targets` (list), or
///                     `base_T_camera` with `base_T_target` / `base_T_targets`; a pose is
///                     {x, y, z (mm), roll, pitch, yaw (deg)}
///   jitter            `jitter` (above); default none
///   render            `blur_sigma_px` 0.6, `noise_sigma` 2.0 (renderer defaults)
///   seed              `seed` 1: noise and jitter; the same seed gives the same frames
///   base_T_camera     the camera in the robot base frame; required with base_T_target(s) and
///                     with flange_target
///   flange_target     optional, a calibration board on the simulated robot's flange, shown while
///                     Camera::setFlangePose holds a pose (sim::SimFlangeTarget):
///                       `target` or `target_file` (exactly one), `flange_T_target` (required),
///                       `robot_noise: {mm, deg}` (per-axis 1 sigma, Gaussian; default 0),
///                       `gross_outliers: {every, mm, deg}` (every >= 1; mm or deg > 0; default
///                       none), `seed` (default: derived from the sim seed)
using SimCameraConfig = sim::SimSceneConfig;

enum class TriggerMode { kSoftware, kFreeRun };

/// `gige`: GigE Vision and USB3 Vision cameras through Aravis 0.8.
struct GigeCameraConfig {
  std::string id;  ///< Aravis device id, serial, or IP address; "" = first camera found
  std::string pixel_format = "Mono8";  ///< Mono8 | Mono16 | Bayer{RG,GR,GB,BG}8 (converted to grey)
  double exposure_us = 10000;          ///< <= 0: leave the camera's setting
  TriggerMode trigger = TriggerMode::kSoftware;  ///< `software` | `free_run`
  int packet_size = 0;   ///< GigE only, bytes; 0 = negotiated (use ~1400 on loopback/VPN)
  int buffer_count = 4;  ///< stream buffers
  /// After a grab timed out, the next grab first waits up to this long for the late frame of the
  /// old trigger and drops it (so it is not taken for the new one). 0 = don't wait.
  int late_frame_wait_ms = 100;
  double frame_rate_hz = 0;  ///< 0 = leave; sets AcquisitionFrameRate when available
  /// Extra GenICam features set after the above, "Name=value" separated by spaces, e.g.
  /// "Gain=2.0 BlackLevel=0". "" = none.
  std::string features;
  /// Also enumerate Aravis' in-process simulated camera ("Fake_1"); for tests and commissioning.
  bool enable_fake_interface = false;
};

/// `v4l2`: UVC / V4L2 cameras through ViSP's vpV4l2Grabber.
struct V4l2CameraConfig {
  std::string device = "/dev/video0";
  int width = 640;  ///< requested capture size
  int height = 480;
  int buffers = 3;  ///< driver ring buffers; stale ones are skipped by timestamp
  int input = 0;    ///< video input (board) index
};

/// Reopening a lost camera with exponential backoff (see ReconnectingCamera).
struct ReconnectPolicy {
  bool enabled = true;                ///< used for gige and v4l2; file and sim never reconnect
  int initial_backoff_ms = 250;       ///< delay before the first reopen attempt after a loss
  double multiplier = 2.0;            ///< each failed attempt multiplies the delay
  int max_backoff_ms = 8000;          ///< cap on the delay
  int timeouts_before_reconnect = 3;  ///< consecutive grab timeouts that count as a loss; 0 = never
  bool require_at_start = true;       ///< the first open failing is a setup error (throws)
};

struct CameraConfig {
  DriverKind driver = DriverKind::kSim;
  FileCameraConfig file;
  SimCameraConfig sim;
  GigeCameraConfig gige;
  V4l2CameraConfig v4l2;
  ReconnectPolicy reconnect;
};

/// Parses the `camera:` mapping. Relative paths are resolved against `base_dir` (the directory of
/// the configuration file). `file` and `key_prefix` feed messages. Throws pickcell::InputError
/// naming the key and what was expected.
CameraConfig parseCameraConfig(const YAML::Node& node, const std::string& file,
                               const std::string& key_prefix,
                               const std::filesystem::path& base_dir);

/// Reads the camera of a YAML file: a daemon configuration (pickcelld.yaml: its `camera:` section,
/// the other keys unread) or a file whose top level is the camera mapping. Relative paths are
/// resolved against the file's directory. Throws pickcell::InputError.
CameraConfig loadCameraConfigFile(const std::filesystem::path& path);

/// Creates the configured driver; gige and v4l2 come wrapped in a ReconnectingCamera when
/// `reconnect.enabled`. Throws pickcell::InputError (bad values) or CameraError (device).
std::unique_ptr<Camera> makeCamera(const CameraConfig& config);

}  // namespace pickcell::camera
