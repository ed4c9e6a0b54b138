#include "sim_camera.hpp"

#include <exception>
#include <stdexcept>
#include <string>

namespace pickcell::camera {

SimCamera::SimCamera(SimCameraConfig config) : scene_(std::move(config)) {}

// The next frame of the kind setFlangePose asked for; throws what the scene throws, and
// std::invalid_argument for a flange pose the scene cannot take.
sim::SimFrame SimCamera::render() {
  if (!base_T_flange_) return scene_.next();
  if (!scene_.hasFlangeTarget()) {
    throw std::invalid_argument(
        "a flange pose is set but camera.sim has no flange_target (the board on the flange)");
  }
  if (!base_T_flange_->matrix().allFinite()) {
    throw std::invalid_argument("the flange pose is not finite");
  }
  return scene_.nextFlange(*base_T_flange_);
}

GrabResult SimCamera::grab(std::chrono::milliseconds /*timeout*/) {
  GrabResult result;
  sim::SimFrame frame;
  try {
    frame = render();
  } catch (const std::exception& e) {
    result.status = GrabStatus::kError;
    result.message = std::string("sim render failed: ") + e.what();
    return result;
  }
  result.status = GrabStatus::kOk;
  result.image = std::move(frame.image);
  result.timestamp = std::chrono::steady_clock::now();
  result.frame_counter = ++counter_;
  result.simulated_truth =
      SimulatedTruth{frame.pose_index, frame.camera_T_target, frame.base_T_flange};
  return result;
}

CameraInfo SimCamera::info() const {
  const vision::CameraIntrinsics& k = scene_.config().intrinsics;
  return {"sim", "sim", "pickcell renderer", k.width, k.height, "Mono8", 0};
}

}  // namespace pickcell::camera
