// Test and commissioning support: Aravis' GigE Vision camera simulator (ArvGvFakeCamera) running
// inside this process on a local interface, serving a given grey image. The gige driver talks to
// it over real GVCP/GVSP on UDP, like to a camera on the wire.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

namespace pickcell::camera {

class FakeGigeServer {
 public:
  /// Starts the simulator on `interface_address` (GVCP port 3956, so one per address), checking
  /// for software triggers at 500 Hz. Throws CameraError if it does not start (port in use).
  explicit FakeGigeServer(const std::string& serial = "PICKCELL",
                          const std::string& interface_address = "127.0.0.1");
  ~FakeGigeServer();
  FakeGigeServer(const FakeGigeServer&) = delete;
  FakeGigeServer& operator=(const FakeGigeServer&) = delete;

  /// Serves `grey` (CV_8UC1) in every following Mono8 frame: copied to the top-left corner,
  /// the rest black. An empty Mat restores Aravis' own test pattern.
  void setImage(const cv::Mat& grey);
  /// Width x height of the frames the simulator sends (its default region, 512 x 512).
  cv::Size frameSize() const;
  /// The address to put into GigeCameraConfig::id.
  const std::string& address() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickcell::camera
