// The simulated camera's scene: a work target at known poses in front of a known camera, rendered
// one frame at a time with its truth, and optionally a calibration board on a simulated robot's
// flange. The `sim` camera driver (drivers/camera/sim_camera.hpp) is a thin Camera adapter over
// it; tests and tools can use it without any driver.
//
// A work frame (next()) takes the next nominal pose (in turn, wrapping), moves the target in its
// own plane by the jitter, renders it through the camera's full lens model (sim::renderTarget)
// and returns the image with the pose it shows. A flange frame (nextFlange()) renders the board
// where the robot really put it: the recorded flange pose times a drawn robot error. The two kinds
// have separate random sequences, so flange frames change nothing in the work frames (pose order,
// jitter, noise). Deterministic: the same configuration, seed and call order give the same frames.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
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

/// The robot's pose error of one flange frame, D in base_T_flange_true = base_T_flange_recorded * D
/// (D in the flange frame): each translation axis Gaussian with 1 sigma `mm`, each rotation-vector
/// component Gaussian with 1 sigma `deg`. Default: a perfect robot.
struct SimRobotNoise {
  double mm = 0;
  double deg = 0;
};

/// Gross robot errors: every `every`-th flange frame (the every-th, 2 * every-th, ...) D is instead
/// a translation of exactly `mm` in a random direction and a rotation of exactly `deg` about a
/// random axis, to test outlier handling. `every` 0: none.
struct SimGrossOutliers {
  int every = 0;
  double mm = 0;
  double deg = 0;
};

/// A calibration board on the robot's flange (commissioning), placed in the base frame: it needs
/// SimSceneConfig::base_T_camera. The board is rendered with the scene's lens and render options.
struct SimFlangeTarget {
  vision::TargetSpec target;  ///< required; a circle grid or chessboard
  geometry::Transform flange_T_target = geometry::Transform::Identity();  ///< mm
  SimRobotNoise robot_noise;
  SimGrossOutliers gross_outliers;
  /// Robot errors and image noise of flange frames; nullopt: derived from SimSceneConfig::seed.
  std::optional<std::uint64_t> seed;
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
  /// Where the camera is in the robot base frame (mm); required with `flange_target`. The work
  /// poses given in the base frame are already folded into camera_T_targets.
  std::optional<geometry::Transform> base_T_camera;
  std::optional<SimFlangeTarget> flange_target;  ///< default: none (nextFlange() unavailable)
};

/// One rendered frame and the truth of what it shows.
struct SimFrame {
  cv::Mat image;  ///< CV_8UC1, the camera's size
  /// Work frame: which nominal pose (camera_T_targets index). Flange frame: the flange frame's
  /// number, 0 for the first (counted separately from the work frames).
  std::size_t pose_index = 0;
  /// The target in the camera (mm): the work target with jitter, or the flange board where the
  /// robot really put it.
  geometry::Transform camera_T_target = geometry::Transform::Identity();
  /// Flange frames only: where the flange really was (the recorded pose times the robot error).
  std::optional<geometry::Transform> base_T_flange;
};

class SimScene {
 public:
  /// Checks the configuration and inverts the lens once. Throws pickcell::InputError (keys as in
  /// the `sim` YAML section) for missing intrinsics, target or poses, a pose behind the camera,
  /// negative jitter, or an apriltag target (the renderer draws circle grids and chessboards); for
  /// a flange target without base_T_camera, or with a bad board or negative robot errors.
  explicit SimScene(SimSceneConfig config);

  /// Renders the next work frame. The pose and the random sequence advance even when rendering
  /// fails; throws std::invalid_argument when the renderer refuses the options.
  SimFrame next();

  /// Renders the flange board with the robot reporting its flange at `base_T_flange_recorded`
  /// (mm, base frame). The board may be partly or wholly outside the image or behind the camera:
  /// what is not in view is simply not drawn. The flange count and its random sequence advance
  /// even when rendering fails; throws std::invalid_argument when the renderer refuses the
  /// options, std::logic_error without a flange target (see hasFlangeTarget()).
  SimFrame nextFlange(const geometry::Transform& base_T_flange_recorded);
  bool hasFlangeTarget() const { return config_.flange_target.has_value(); }

  /// The pose the next frame will show, without jitter (the nominal pose).
  const geometry::Transform& nextNominalPose() const;
  const SimSceneConfig& config() const { return config_; }

 private:
  geometry::Transform jittered(const geometry::Transform& nominal);
  geometry::Transform robotError(std::size_t flange_frame);

  SimSceneConfig config_;
  std::unique_ptr<PixelRayGrid> rays_;  // the lens inversion, computed once
  std::mt19937_64 rng_;                 // work frames
  std::mt19937_64 flange_rng_;          // flange frames, so they leave the work frames alone
  std::size_t next_pose_ = 0;
  std::size_t flange_frames_ = 0;
};

}  // namespace pickcell::sim
