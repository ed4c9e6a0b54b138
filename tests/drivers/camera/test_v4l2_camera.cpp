#include <gtest/gtest.h>

#include "camera/camera_config.hpp"
#include "camera/v4l2_camera.hpp"

namespace pickcell::camera {
namespace {

// No video device exists on the build machines; what can be checked is the setup error.
TEST(V4l2Camera, MissingDeviceIsACameraErrorNamingTheDevice) {
  V4l2CameraConfig config;
  config.device = "/dev/video_pickcell_missing";
  try {
    V4l2Camera camera(config);
    FAIL() << "no exception";
  } catch (const CameraError& e) {
    EXPECT_EQ(e.driver(), "v4l2");
    EXPECT_EQ(e.device(), config.device);
    EXPECT_NE(std::string(e.what()).find("/dev/video_pickcell_missing"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("no such video device"), std::string::npos) << e.what();
  }
}

TEST(V4l2Camera, NodeThatIsNotAVideoDeviceIsACameraErrorFromViSP) {
  V4l2CameraConfig config;
  config.device = "/dev/null";  // exists, but answers no V4L2 ioctl
  EXPECT_THROW(V4l2Camera{config}, CameraError);
}

TEST(V4l2Camera, FactoryWithReconnectStillFailsClearlyAtStart) {
  CameraConfig config;
  config.driver = DriverKind::kV4l2;
  config.v4l2.device = "/dev/video_pickcell_missing";
  EXPECT_THROW(makeCamera(config), CameraError);
}

}  // namespace
}  // namespace pickcell::camera
