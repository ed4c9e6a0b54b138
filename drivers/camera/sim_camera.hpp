// `sim` driver: a Camera over the simulated scene (sim::SimScene), so the whole cell runs without
// hardware. Each grab renders the scene's next frame; its truth comes with the result
// (GrabResult::simulated_truth), so tests and the service can compare results with it.
#pragma once

#include <cstdint>
#include <optional>

#include "camera.hpp"
#include "camera_config.hpp"
#include "sim/sim_scene.hpp"

namespace pickcell::camera {

/// What the simulated camera showed in one frame (see lastTruth()).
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

  /// Never fails but for the renderer refusing the options (kError). Fills simulated_truth.
  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

  /// Truth of the last frame returned by grab(); nullopt before the first grab. Superseded by
  /// GrabResult::simulated_truth (which needs no knowledge of the camera type); kept until every
  /// user has switched.
  std::optional<SimTruth> lastTruth() const { return last_; }
  /// The pose the next grab will render, without jitter (the nominal pose).
  const geometry::Transform& nextNominalPose() const { return scene_.nextNominalPose(); }
  const SimCameraConfig& config() const { return scene_.config(); }

 private:
  sim::SimScene scene_;
  std::uint64_t counter_ = 0;
  std::optional<SimTruth> last_;
};

}  // namespace pickcell::camera
