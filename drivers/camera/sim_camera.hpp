// `sim` driver: renders the work target at known poses, so the whole cell runs without hardware
// and tests can compare results with the truth of each frame.
#pragma once

#include <memory>
#include <optional>
#include <random>

#include "camera.hpp"
#include "camera_config.hpp"
#include "sim/render.hpp"

namespace pickcell::camera {

/// What the simulated camera showed in one frame.
struct SimTruth {
  std::uint64_t frame_counter = 0;
  std::size_t pose_index = 0;  ///< which nominal pose (camera_T_targets index)
  geometry::Transform camera_T_target = geometry::Transform::Identity();  ///< with jitter, mm
};

class SimCamera : public Camera {
 public:
  /// Throws pickcell::InputError for missing intrinsics, target or poses, or an apriltag target
  /// (the renderer draws circle grids and chessboards).
  explicit SimCamera(SimCameraConfig config);

  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

  /// Truth of the last frame returned by grab(); nullopt before the first grab.
  std::optional<SimTruth> lastTruth() const { return last_; }
  /// The pose the next grab will render, without jitter (the nominal pose).
  const geometry::Transform& nextNominalPose() const;
  const SimCameraConfig& config() const { return config_; }

 private:
  SimCameraConfig config_;
  std::unique_ptr<sim::PixelRayGrid> rays_;  // the lens inversion, computed once
  std::mt19937_64 rng_;
  std::size_t next_pose_ = 0;
  std::uint64_t counter_ = 0;
  std::optional<SimTruth> last_;
};

}  // namespace pickcell::camera
