// The simulated camera's scene: a work target at known poses in front of a known camera, rendered
// one frame at a time with its truth. The `sim` camera driver (drivers/camera/sim_camera.hpp) is a
// thin Camera adapter over it; tests and tools can use it without any driver.
//
// Each frame takes the next nominal pose (in turn, wrapping), moves the target in its own plane by
// the jitter, renders it through the camera's full lens model (sim::renderTarget) and returns the
// image with the pose it shows. Deterministic: the same configuration and seed give the same
// frames.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::sim {

/// Per-frame random displacement of the target in its own plane, uniform in [-a, +a]: x and y by
/// `translation_mm`, rotation about the target's z axis by `rotation_deg`. Models parts that lie
/// at a different place on every pick. Applied as camera_T_target = nominal * delta.
struct SimJitter {
  double translation_mm = 0;
  double rotation_deg = 0;
};

/// What the scene is made of. The `sim` camera's configuration (camera::SimCameraConfig, read from
/// the `camera.sim` YAML section) is this struct.
struct SimSceneConfig {
  vision::CameraIntrinsics intrinsics;  ///< required
  vision::TargetSpec target;            ///< required; a circle grid or chessboard
  /// Nominal poses of the target in the camera (mm), used in turn, one per frame (wrapping).
  std::vector<geometry::Transform> camera_T_targets;
  SimJitter jitter;        ///< default: none
  RenderOptions render;    ///< renderer defaults (blur 0.6 px, noise 2.0 grey levels)
  std::uint64_t seed = 1;  ///< noise and jitter; the same seed gives the same frames
};

/// One rendered frame and the truth of what it shows.
struct SimFrame {
  cv::Mat image;               ///< CV_8UC1, the camera's size
  std::size_t pose_index = 0;  ///< which nominal pose (camera_T_targets index)
  geometry::Transform camera_T_target = geometry::Transform::Identity();  ///< with jitter, mm
};

class SimScene {
 public:
  /// Checks the configuration and inverts the lens once. Throws pickcell::InputError (keys as in
  /// the `sim` YAML section) for missing intrinsics, target or poses, a pose behind the camera,
  /// negative jitter, or an apriltag target (the renderer draws circle grids and chessboards).
  explicit SimScene(SimSceneConfig config);

  /// Renders the next frame. The pose and the random sequence advance even when rendering fails;
  /// throws std::invalid_argument when the renderer refuses the options.
  SimFrame next();

  /// The pose the next frame will show, without jitter (the nominal pose).
  const geometry::Transform& nextNominalPose() const;
  const SimSceneConfig& config() const { return config_; }

 private:
  geometry::Transform jittered(const geometry::Transform& nominal);

  SimSceneConfig config_;
  std::unique_ptr<PixelRayGrid> rays_;  // the lens inversion, computed once
  std::mt19937_64 rng_;
  std::size_t next_pose_ = 0;
};

}  // namespace pickcell::sim
