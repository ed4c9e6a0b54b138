// The gige driver against Aravis' own simulators: the in-process "Fake" interface camera
// (free-running, so stale buffers pile up) and the GigE Vision simulator on 127.0.0.1 (real
// GVCP/GVSP over UDP, honours the software trigger, can be switched off to lose the camera).
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "camera/fake_gige_server.hpp"
#include "camera/gige_camera.hpp"
#include "camera/reconnecting_camera.hpp"
#include "camera/sim_camera.hpp"
#include "io/errors.hpp"
#include "support/camera_fixtures.hpp"

namespace pickcell::camera {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

GigeCameraConfig inProcessFake() {
  GigeCameraConfig c;
  c.enable_fake_interface = true;
  c.id = "Fake_1";
  c.exposure_us = 2000;
  return c;
}

GigeCameraConfig loopback(const FakeGigeServer& server) {
  GigeCameraConfig c;
  c.id = server.address();
  c.packet_size = 1400;  // below the loopback MTU, like a camera on a plain 1500-byte LAN
  c.exposure_us = 1000;
  return c;
}

TEST(GigeCamera, InProcessFakeAppliesExposureAndPixelFormat) {
  GigeCamera camera(inProcessFake());
  const CameraInfo info = camera.info();
  EXPECT_EQ(info.driver, "gige");
  EXPECT_EQ(info.pixel_format, "Mono8");
  EXPECT_NEAR(info.exposure_us, 2000, 1);
  EXPECT_EQ(info.width, 512);
  EXPECT_EQ(info.height, 512);

  GigeCameraConfig mono16 = inProcessFake();
  mono16.pixel_format = "Mono16";
  mono16.exposure_us = 3500;
  GigeCamera camera16(mono16);
  EXPECT_EQ(camera16.info().pixel_format, "Mono16");
  EXPECT_NEAR(camera16.info().exposure_us, 3500, 1);
  const GrabResult r = camera16.grab(milliseconds(2000));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.image.type(), CV_8UC1);  // converted to 8 bit
  double lo = 0, hi = 0;
  cv::minMaxLoc(r.image, &lo, &hi);
  EXPECT_LT(lo, hi) << "the test pattern should not be flat";
}

TEST(GigeCamera, InProcessFakeNeverReturnsAFrameOlderThanTheGrab) {
  GigeCamera camera(inProcessFake());
  std::uint64_t previous_id = 0;
  for (int i = 1; i <= 5; ++i) {
    // Meanwhile the free-running fake fills every stream buffer with old frames.
    std::this_thread::sleep_for(milliseconds(60));
    const auto before = Clock::now();
    const GrabResult r = camera.grab(milliseconds(2000));
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_GE(r.timestamp, before) << "grab " << i << " returned a buffered frame";
    EXPECT_LE(r.timestamp, Clock::now());
    EXPECT_EQ(r.frame_counter, static_cast<std::uint64_t>(i));
    if (i > 1) {
      EXPECT_GT(r.device_frame_id, previous_id);
    }
    previous_id = r.device_frame_id;
    EXPECT_EQ(r.image.type(), CV_8UC1);
    EXPECT_EQ(r.image.cols, 512);
  }
  EXPECT_GE(camera.statistics().stale_discarded, 4u) << "the stale path was not exercised";
}

TEST(GigeCamera, SetupErrorsThrowWithContext) {
  GigeCameraConfig unknown = inProcessFake();
  unknown.id = "No_Such_Camera_42";
  try {
    GigeCamera camera(unknown);
    FAIL() << "no exception";
  } catch (const CameraError& e) {
    EXPECT_NE(std::string(e.what()).find("No_Such_Camera_42"), std::string::npos) << e.what();
  }
  GigeCameraConfig format = inProcessFake();
  format.pixel_format = "YUV422_8";
  EXPECT_THROW(GigeCamera{format}, InputError);
  GigeCameraConfig feature = inProcessFake();
  feature.features = "NoSuchFeature=3";
  EXPECT_THROW(GigeCamera{feature}, CameraError);
}

TEST(GigeCamera, LoopbackSoftwareTriggerDeliversTheServedImageFresh) {
  FakeGigeServer server("PICKTEST");
  SimCameraConfig sim = testing::testSimConfig();
  SimCamera renderer(sim);
  const cv::Mat rendered = renderer.grab(milliseconds(100)).image;
  ASSERT_EQ(rendered.size(), server.frameSize());
  server.setImage(rendered);

  GigeCamera camera(loopback(server));
  EXPECT_EQ(camera.info().pixel_format, "Mono8");
  EXPECT_NEAR(camera.info().exposure_us, 1000, 1);

  std::uint64_t previous_id = 0;
  for (int i = 1; i <= 4; ++i) {
    const auto before = Clock::now();
    const GrabResult r = camera.grab(milliseconds(1000));
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_GE(r.timestamp, before);
    // Every packet made it through in order: the image is the rendered one, bit for bit.
    EXPECT_EQ(cv::norm(r.image, rendered, cv::NORM_INF), 0) << "grab " << i;
    EXPECT_FALSE(r.simulated_truth.has_value()) << "a real camera knows no truth";
    if (i > 1) {
      EXPECT_EQ(r.device_frame_id, previous_id + 1) << "one trigger, one frame";
    }
    previous_id = r.device_frame_id;
  }
  EXPECT_EQ(camera.statistics().triggers, 4u);
}

TEST(GigeCamera, LoopbackLateFrameOfATimedOutTriggerIsNotTakenForTheNextOne) {
  FakeGigeServer server("PICKLATE");
  GigeCamera camera(loopback(server));
  const GrabResult first = camera.grab(milliseconds(1000));
  ASSERT_TRUE(first.ok()) << first.message;

  // 0 ms: the trigger goes out but the frame usually cannot arrive in time. On a loaded machine
  // the trigger's acknowledgement can come after the frame, which is then rightly delivered (it
  // answers this trigger): try again until a grab misses its frame.
  GrabResult missed;
  std::uint64_t delivered = 1;
  std::uint64_t last_id = first.device_frame_id;
  for (int attempt = 0; attempt < 20; ++attempt) {
    missed = camera.grab(milliseconds(0));
    if (!missed.ok()) break;
    ++delivered;
    last_id = missed.device_frame_id;
  }
  ASSERT_EQ(missed.status, GrabStatus::kTimeout) << missed.message;
  const std::uint64_t stale_before = camera.statistics().stale_discarded;

  const auto before = Clock::now();
  const GrabResult next = camera.grab(milliseconds(1000));
  ASSERT_TRUE(next.ok()) << next.message;
  EXPECT_GE(next.timestamp, before);
  // last + 1 answered the missed trigger and was dropped; this frame answers the new one.
  EXPECT_EQ(next.device_frame_id, last_id + 2);
  EXPECT_EQ(camera.statistics().stale_discarded, stale_before + 1);
  EXPECT_EQ(next.frame_counter, delivered + 1);
}

TEST(GigeCamera, LoopbackCameraLossIsReportedAndReopenedWhileRunning) {
  auto server = std::make_unique<FakeGigeServer>("PICKLOST");
  const GigeCameraConfig config = loopback(*server);
  ReconnectPolicy policy;
  policy.initial_backoff_ms = 100;
  policy.max_backoff_ms = 400;
  ReconnectingCamera camera([config] { return std::make_unique<GigeCamera>(config); }, policy);
  ASSERT_TRUE(camera.grab(milliseconds(1000)).ok());

  server.reset();  // the camera goes away: the trigger command gets no answer
  const GrabResult lost = camera.grab(milliseconds(500));
  EXPECT_EQ(lost.status, GrabStatus::kDisconnected) << lost.message;
  EXPECT_FALSE(camera.connected());

  // It comes back (a power cycle). Meanwhile grabs keep returning promptly without throwing.
  server = std::make_unique<FakeGigeServer>("PICKLOST");
  GrabResult back;
  int disconnected_grabs = 0;
  const auto give_up = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < give_up) {
    const auto start = Clock::now();
    back = camera.grab(milliseconds(200));
    if (back.ok()) break;
    EXPECT_EQ(back.status, GrabStatus::kDisconnected) << back.message;
    EXPECT_LT(Clock::now() - start, std::chrono::seconds(4)) << back.message;
    ++disconnected_grabs;
    std::this_thread::sleep_for(milliseconds(20));
  }
  ASSERT_TRUE(back.ok()) << back.message;
  EXPECT_GE(disconnected_grabs, 1);
  EXPECT_TRUE(camera.connected());
  EXPECT_EQ(camera.reopenCount(), 1);
  EXPECT_EQ(back.frame_counter, 2u) << "frame counter continues across the reopen";
  EXPECT_EQ(camera.info().driver, "gige");
}

}  // namespace
}  // namespace pickcell::camera
