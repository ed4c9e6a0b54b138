#include "reconnecting_camera.hpp"

#include <algorithm>
#include <cmath>

namespace pickcell::camera {

ReconnectingCamera::ReconnectingCamera(Opener open, ReconnectPolicy policy, Clock clock)
    : open_(std::move(open)), policy_(policy), clock_(std::move(clock)) {
  try {
    inner_ = open_();
    last_info_ = inner_->info();
  } catch (const CameraError& e) {
    if (policy_.require_at_start) throw;
    last_failure_ = e.what();
    lose(now());
  }
}

std::chrono::steady_clock::time_point ReconnectingCamera::now() const {
  return clock_ ? clock_() : std::chrono::steady_clock::now();
}

std::chrono::milliseconds ReconnectingCamera::backoff(int k) const {
  const double delay =
      policy_.initial_backoff_ms * std::pow(policy_.multiplier, std::max(0, k - 1));
  return std::chrono::milliseconds(
      static_cast<std::int64_t>(std::min(delay, static_cast<double>(policy_.max_backoff_ms))));
}

void ReconnectingCamera::lose(std::chrono::steady_clock::time_point when) {
  if (release_.valid()) release_.wait();  // at most one release in flight
  release_ = std::async(std::launch::async, [lost = std::move(inner_)]() mutable { lost.reset(); });
  failed_attempts_ = 0;
  consecutive_timeouts_ = 0;
  next_attempt_ = when + backoff(1);
}

bool ReconnectingCamera::tryOpen(std::string* failure) {
  try {
    inner_ = open_();
    last_info_ = inner_->info();
    inner_->setFlangePose(base_T_flange_);
    return true;
  } catch (const std::exception& e) {
    // Grab never throws: a configuration error found on reopen is reported like a device error.
    *failure = e.what();
    return false;
  }
}

GrabResult ReconnectingCamera::grab(std::chrono::milliseconds timeout) {
  if (!inner_) {
    if (release_.valid() && release_.wait_for(timeout) != std::future_status::ready) {
      GrabResult result;
      result.status = GrabStatus::kDisconnected;
      result.message = "camera lost; still releasing it (" + last_failure_ + ")";
      return result;
    }
    const auto t = now();
    if (t < next_attempt_) {
      const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next_attempt_ - t);
      GrabResult result;
      result.status = GrabStatus::kDisconnected;
      result.message = "camera lost; next reopen attempt in " + std::to_string(wait.count()) +
                       " ms" + (last_failure_.empty() ? "" : " (last: " + last_failure_ + ")");
      return result;
    }
    std::string failure;
    if (!tryOpen(&failure)) {
      ++failed_attempts_;
      last_failure_ = failure;
      next_attempt_ = now() + backoff(failed_attempts_ + 1);
      GrabResult result;
      result.status = GrabStatus::kDisconnected;
      result.message = "reopen attempt " + std::to_string(failed_attempts_) + " failed: " + failure;
      return result;
    }
    ++reopens_;
    failed_attempts_ = 0;
    last_failure_.clear();
  }

  GrabResult result = inner_->grab(timeout);
  switch (result.status) {
    case GrabStatus::kOk:
      consecutive_timeouts_ = 0;
      result.frame_counter = ++counter_;
      break;
    case GrabStatus::kDisconnected:
      last_failure_ = result.message;
      lose(now());
      break;
    case GrabStatus::kTimeout:
      ++consecutive_timeouts_;
      if (policy_.timeouts_before_reconnect > 0 &&
          consecutive_timeouts_ >= policy_.timeouts_before_reconnect) {
        result.status = GrabStatus::kDisconnected;
        result.message = std::to_string(consecutive_timeouts_) +
                         " consecutive timeouts, reopening the camera (" + result.message + ")";
        last_failure_ = result.message;
        lose(now());
      }
      break;
    case GrabStatus::kError:
      consecutive_timeouts_ = 0;
      break;
  }
  return result;
}

void ReconnectingCamera::setFlangePose(const std::optional<geometry::Transform>& base_T_flange) {
  base_T_flange_ = base_T_flange;
  if (inner_) inner_->setFlangePose(base_T_flange);
}

CameraInfo ReconnectingCamera::info() const {
  return inner_ ? inner_->info() : last_info_;
}

}  // namespace pickcell::camera
