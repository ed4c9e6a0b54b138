#include "support/scripted_camera.hpp"

namespace pickcell::camera {

ScriptedCamera::ScriptedCamera(std::vector<Step> steps, bool loop, CameraInfo info)
    : steps_(std::move(steps)), loop_(loop), info_(std::move(info)) {}

GrabResult ScriptedCamera::grab(std::chrono::milliseconds timeout) {
  ++grabs_;
  last_timeout_ = timeout;
  GrabResult result;
  if (next_ >= steps_.size() && loop_ && !steps_.empty()) next_ = 0;
  if (next_ >= steps_.size()) {
    result.status = GrabStatus::kError;
    result.message = "script exhausted after " + std::to_string(steps_.size()) + " steps";
    return result;
  }
  const Step& step = steps_[next_++];
  result.status = step.status;
  result.message = step.message;
  if (step.status == GrabStatus::kOk) {
    result.image = step.image.clone();
    result.timestamp = std::chrono::steady_clock::now();
    result.frame_counter = ++counter_;
    result.simulated_truth = step.simulated_truth;
  }
  return result;
}

}  // namespace pickcell::camera
