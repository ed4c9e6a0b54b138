#include "sim_camera.hpp"

#include <exception>
#include <string>

namespace pickcell::camera {

SimCamera::SimCamera(SimCameraConfig config) : scene_(std::move(config)) {}

GrabResult SimCamera::grab(std::chrono::milliseconds /*timeout*/) {
  GrabResult result;
  sim::SimFrame frame;
  try {
    frame = scene_.next();
  } catch (const std::exception& e) {
    result.status = GrabStatus::kError;
    result.message = std::string("sim render failed: ") + e.what();
    return result;
  }
  result.status = GrabStatus::kOk;
  result.image = std::move(frame.image);
  result.timestamp = std::chrono::steady_clock::now();
  result.frame_counter = ++counter_;
  result.simulated_truth = SimulatedTruth{frame.pose_index, frame.camera_T_target};
  last_ = SimTruth{result.frame_counter, frame.pose_index, frame.camera_T_target};
  return result;
}

CameraInfo SimCamera::info() const {
  const vision::CameraIntrinsics& k = scene_.config().intrinsics;
  return {"sim", "sim", "pickcell renderer", k.width, k.height, "Mono8", 0};
}

}  // namespace pickcell::camera
