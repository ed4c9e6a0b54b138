// Keeps a camera available while the service runs: when the inner camera reports a loss, it is
// dropped and reopened with exponential backoff. Usable with any driver.
//
// Releasing a lost device can block for seconds (Aravis retries each GVCP write to a camera that
// is gone), so the lost camera is destroyed on a helper thread; reopening waits until that has
// finished, so the old session can never disturb the new one.
#pragma once

#include <functional>
#include <future>
#include <memory>
#include <optional>

#include "camera.hpp"
#include "camera_config.hpp"

namespace pickcell::camera {

class ReconnectingCamera : public Camera {
 public:
  /// Opens the inner camera; throws what it throws when it fails (CameraError: device problem).
  using Opener = std::function<std::unique_ptr<Camera>()>;
  using Clock = std::function<std::chrono::steady_clock::time_point()>;

  /// Opens once at construction. If that fails with CameraError and `policy.require_at_start`,
  /// the error propagates; otherwise the first reopen is scheduled. Other exceptions (bad
  /// configuration) always propagate. `clock` defaults to steady_clock::now (tests pass a fake).
  ReconnectingCamera(Opener open, ReconnectPolicy policy, Clock clock = {});

  /// Without an inner camera: returns kDisconnected at once (after waiting at most `timeout` for
  /// the lost camera's release) unless a reopen attempt is due, in which case it tries (and grabs
  /// on success). Attempt k after a loss happens no earlier than
  /// min(initial * multiplier^(k-1), max) after attempt k-1 (attempt 0 = the loss).
  /// frame_counter is renumbered so it keeps increasing across reopens; the rest of the inner
  /// camera's result (image, timestamp, device_frame_id, simulated_truth) is passed on as is.
  GrabResult grab(std::chrono::milliseconds timeout) override;
  /// The inner camera's info; the last known one while disconnected.
  CameraInfo info() const override;
  /// Passed on to the inner camera, and kept for a reopened one.
  void setFlangePose(const std::optional<geometry::Transform>& base_T_flange) override;

  bool connected() const { return inner_ != nullptr; }
  int reopenCount() const { return reopens_; }             ///< successful reopens after a loss
  int failedAttempts() const { return failed_attempts_; }  ///< since the last loss
  std::chrono::steady_clock::time_point nextAttempt() const { return next_attempt_; }
  /// The delay before attempt `k` (1-based) after a loss.
  std::chrono::milliseconds backoff(int k) const;

 private:
  std::chrono::steady_clock::time_point now() const;
  void lose(std::chrono::steady_clock::time_point when);
  bool tryOpen(std::string* failure);

  Opener open_;
  ReconnectPolicy policy_;
  Clock clock_;
  std::unique_ptr<Camera> inner_;
  std::future<void> release_;  // destruction of the lost inner camera; its destructor waits
  CameraInfo last_info_;
  std::chrono::steady_clock::time_point next_attempt_{};
  int failed_attempts_ = 0;
  int reopens_ = 0;
  int consecutive_timeouts_ = 0;
  std::uint64_t counter_ = 0;
  std::string last_failure_;
  std::optional<geometry::Transform> base_T_flange_;  // the last setFlangePose, for a reopen
};

}  // namespace pickcell::camera
