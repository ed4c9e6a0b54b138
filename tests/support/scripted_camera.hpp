// The fake behind the Camera interface for tests of the pick cycle: returns given frames and
// statuses in order.
#pragma once

#include <deque>
#include <optional>
#include <vector>

#include "camera/camera.hpp"

namespace pickcell::camera {

class ScriptedCamera : public Camera {
 public:
  struct Step {
    GrabStatus status = GrabStatus::kOk;
    cv::Mat image;                                  ///< for kOk; must be CV_8UC1
    std::string message;                            ///< for the other statuses
    std::optional<SimulatedTruth> simulated_truth;  ///< for kOk: returned with the frame
  };
  static Step frame(cv::Mat image) { return {GrabStatus::kOk, std::move(image), {}, {}}; }
  /// A frame that says what it shows, like the sim driver's.
  static Step simulatedFrame(cv::Mat image, SimulatedTruth truth) {
    return {GrabStatus::kOk, std::move(image), {}, std::move(truth)};
  }
  static Step timeout() { return {GrabStatus::kTimeout, {}, "scripted timeout", {}}; }
  static Step disconnected() { return {GrabStatus::kDisconnected, {}, "scripted disconnect", {}}; }
  static Step error(std::string message) {
    return {GrabStatus::kError, {}, std::move(message), {}};
  }

  /// `loop`: start again at the first step after the last; otherwise further grabs return kError
  /// "script exhausted".
  explicit ScriptedCamera(std::vector<Step> steps, bool loop = false,
                          CameraInfo info = {"scripted", "scripted", "", 0, 0, "Mono8", 0});

  GrabResult grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override { return info_; }

  void append(Step step) { steps_.push_back(std::move(step)); }
  std::size_t grabCount() const { return grabs_; }
  /// The timeout passed to the last grab() call.
  std::chrono::milliseconds lastTimeout() const { return last_timeout_; }

 private:
  std::vector<Step> steps_;
  bool loop_;
  CameraInfo info_;
  std::size_t next_ = 0;
  std::size_t grabs_ = 0;
  std::uint64_t counter_ = 0;
  std::chrono::milliseconds last_timeout_{0};
};

}  // namespace pickcell::camera
