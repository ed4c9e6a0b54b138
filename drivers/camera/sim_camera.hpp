// `sim` driver: a Camera over the simulated scene (sim::SimScene), so the whole cell runs without
// hardware. Each grab renders the scene's next frame: the work piece, or, while setFlangePose
// holds a pose, the calibration board on the simulated robot's flange (`flange_target`). Its truth
// comes with the result (GrabResult::simulated_truth), so tests and the service can compare
// results with it.
#pragma once

#include <cstdint>
#include <optional>

#include "camera.hpp"
#include "camera_config.hpp"
#include "sim/sim_scene.hpp"

namespace pickcell::camera {

class SimCamera : public Camera {
 public:
  /// Throws pickcell::InputError for missing intrinsics, target or poses, or an apriltag target
  /// (the renderer draws circle grids and chessboards), or a bad flange target.
  explicit SimCamera(SimCameraConfig config);

  /// Never fails but for the renderer refusing the options, a flange pose without a configured
  /// flange target or a non-finite flange pose (kError). Fills simulated_truth.
  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

  /// With a pose, every grab shows the flange board (the work poses do not advance); with
  /// nullopt, the work piece. Kept until changed.
  void setFlangePose(const std::optional<geometry::Transform>& base_T_flange) override {
    base_T_flange_ = base_T_flange;
  }

  /// The work pose the next work frame will render, without jitter (the nominal pose).
  const geometry::Transform& nextNominalPose() const { return scene_.nextNominalPose(); }
  const SimCameraConfig& config() const { return scene_.config(); }

 private:
  sim::SimFrame render();

  sim::SimScene scene_;
  std::optional<geometry::Transform> base_T_flange_;  // recorded flange pose; nullopt: work frames
  std::uint64_t counter_ = 0;
};

}  // namespace pickcell::camera
