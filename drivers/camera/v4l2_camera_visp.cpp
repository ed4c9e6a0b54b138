// Compiled as C++17: ViSP 3.5's headers do not parse as C++20.
#include "v4l2_camera.hpp"

#include <sys/time.h>

#include <visp3/core/vpException.h>
#include <visp3/core/vpImage.h>
#include <visp3/sensor/vpV4l2Grabber.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

namespace pickcell::camera {

struct V4l2Camera::Impl {
  V4l2CameraConfig config;
  vpV4l2Grabber grabber;
  vpImage<unsigned char> frame;
  CameraInfo info;
  std::uint64_t counter = 0;
};

V4l2Camera::V4l2Camera(const V4l2CameraConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  std::error_code ec;
  // ViSP reports a missing node only as a generic open failure; say plainly what is wrong.
  if (!std::filesystem::exists(config.device, ec)) {
    throw CameraError("v4l2", config.device,
                      "no such video device (is the camera plugged in? see `ls /dev/video*`)");
  }
  try {
    impl_->grabber.setVerboseMode(false);
    impl_->grabber.setDevice(config.device);
    impl_->grabber.setInput(static_cast<unsigned>(config.input));
    impl_->grabber.setScale(1);
    impl_->grabber.setWidth(static_cast<unsigned>(config.width));
    impl_->grabber.setHeight(static_cast<unsigned>(config.height));
    impl_->grabber.setNBuffers(static_cast<unsigned>(config.buffers));
    impl_->grabber.open(impl_->frame);
  } catch (const vpException& e) {
    throw CameraError("v4l2", config.device, std::string("cannot open: ") + e.getMessage());
  }
  impl_->info = {"v4l2",
                 config.device,
                 "V4L2",
                 static_cast<int>(impl_->frame.getWidth()),
                 static_cast<int>(impl_->frame.getHeight()),
                 "grey (converted by ViSP)",
                 0};
}

V4l2Camera::~V4l2Camera() {
  try {
    impl_->grabber.close();
  } catch (const vpException&) {
    // closing anyway
  }
}

GrabResult V4l2Camera::grab(std::chrono::milliseconds timeout) {
  using Clock = std::chrono::steady_clock;
  GrabResult result;
  const std::string name = "v4l2 camera '" + impl_->config.device + "': ";
  const auto start = Clock::now();
  const auto deadline = start + timeout;
  const long long start_us =
      std::chrono::duration_cast<std::chrono::microseconds>(start.time_since_epoch()).count();
  // Frames already in the ring buffers predate the call; up to `buffers` of them can be queued,
  // so at most buffers + 1 reads reach a fresh one.
  for (int attempt = 0; attempt <= impl_->config.buffers; ++attempt) {
    struct timeval stamp {};
    try {
      impl_->grabber.acquire(impl_->frame, stamp);
    } catch (const vpException& e) {
      std::error_code ec;
      result.status = std::filesystem::exists(impl_->config.device, ec) ? GrabStatus::kError
                                                                        : GrabStatus::kDisconnected;
      result.message = name + e.getMessage();
      return result;
    }
    const auto now = Clock::now();
    const long long now_us =
        std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count();
    long long stamp_us = static_cast<long long>(stamp.tv_sec) * 1000000LL + stamp.tv_usec;
    // UVC stamps with CLOCK_MONOTONIC (steady_clock on Linux). A driver using another clock gives
    // stamps far from now: then only the count of reads can tell fresh from queued frames.
    const bool monotonic_stamp = stamp_us > 0 && std::llabs(now_us - stamp_us) < 3600LL * 1000000LL;
    const bool fresh = monotonic_stamp ? stamp_us >= start_us : attempt == impl_->config.buffers;
    if (!monotonic_stamp) stamp_us = now_us;
    if (fresh) {
      result.image = cv::Mat(static_cast<int>(impl_->frame.getHeight()),
                             static_cast<int>(impl_->frame.getWidth()), CV_8UC1);
      std::memcpy(result.image.data, impl_->frame.bitmap, impl_->frame.getSize());
      result.status = GrabStatus::kOk;
      result.timestamp = Clock::time_point(std::chrono::microseconds(stamp_us));
      result.frame_counter = ++impl_->counter;
      return result;
    }
    if (now > deadline) break;
  }
  result.status = GrabStatus::kTimeout;
  result.message =
      name + "no frame newer than the grab call within " + std::to_string(timeout.count()) + " ms";
  return result;
}

CameraInfo V4l2Camera::info() const {
  return impl_->info;
}

}  // namespace pickcell::camera
