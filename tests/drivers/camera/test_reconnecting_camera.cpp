#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "camera/reconnecting_camera.hpp"
#include "io/errors.hpp"
#include "support/scripted_camera.hpp"

namespace pickcell::camera {
namespace {

using std::chrono::milliseconds;
using TimePoint = std::chrono::steady_clock::time_point;

cv::Mat frame(int value) {
  return cv::Mat(4, 4, CV_8UC1, cv::Scalar(value));
}

// A fake clock and an opener that fails a given number of times, recording when it was called.
struct Harness {
  TimePoint t0 = TimePoint{} + std::chrono::hours(1);
  TimePoint now = t0;
  int failures_left = 0;
  std::vector<std::int64_t> attempts_ms;  // opener calls, ms after t0
  std::vector<ScriptedCamera::Step> script;

  ReconnectingCamera::Opener opener() {
    return [this]() -> std::unique_ptr<Camera> {
      attempts_ms.push_back(std::chrono::duration_cast<milliseconds>(now - t0).count());
      if (failures_left > 0) {
        --failures_left;
        throw CameraError("scripted", "cam0", "not found");
      }
      return std::make_unique<ScriptedCamera>(script);
    };
  }
  ReconnectingCamera::Clock clock() {
    return [this] { return now; };
  }
  void at(int ms) { now = t0 + milliseconds(ms); }
};

ReconnectPolicy policy() {
  ReconnectPolicy p;
  p.initial_backoff_ms = 100;
  p.multiplier = 2;
  p.max_backoff_ms = 350;
  p.timeouts_before_reconnect = 2;
  return p;
}

TEST(ScriptedCamera, ReturnsStepsInOrderThenReportsExhaustion) {
  ScriptedCamera camera({ScriptedCamera::frame(frame(1)), ScriptedCamera::timeout(),
                         ScriptedCamera::disconnected(), ScriptedCamera::frame(frame(2))});
  GrabResult r = camera.grab(milliseconds(5));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.image.at<unsigned char>(0, 0), 1);
  EXPECT_EQ(r.frame_counter, 1u);
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kTimeout);
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kDisconnected);
  r = camera.grab(milliseconds(7));
  EXPECT_EQ(r.frame_counter, 2u);
  EXPECT_EQ(camera.lastTimeout(), milliseconds(7));
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kError);
  EXPECT_EQ(camera.grabCount(), 5u);
}

TEST(ReconnectingCamera, FirstOpenFailureThrowsWhenRequiredAtStart) {
  Harness h;
  h.failures_left = 1;
  EXPECT_THROW(ReconnectingCamera(h.opener(), policy(), h.clock()), CameraError);
}

TEST(ReconnectingCamera, RetriesWithExponentialBackoffUntilTheCameraComesBack) {
  Harness h;
  h.failures_left = 4;  // the attempt at construction and three reopen attempts
  h.script = {ScriptedCamera::frame(frame(9))};
  ReconnectPolicy p = policy();
  p.require_at_start = false;
  ReconnectingCamera camera(h.opener(), p, h.clock());
  EXPECT_FALSE(camera.connected());

  // Grab every 10 ms; the opener must only be called after delays of 100, 200, 350 (capped),
  // 350 (capped) ms.
  GrabResult r;
  for (int ms = 0; ms <= 1100 && !r.ok(); ms += 10) {
    h.at(ms);
    r = camera.grab(milliseconds(50));
    if (!r.ok()) {
      EXPECT_EQ(r.status, GrabStatus::kDisconnected);
    }
  }
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(h.attempts_ms, (std::vector<std::int64_t>{0, 100, 300, 650, 1000}));
  EXPECT_EQ(camera.backoff(1), milliseconds(100));
  EXPECT_EQ(camera.backoff(2), milliseconds(200));
  EXPECT_EQ(camera.backoff(3), milliseconds(350));
  EXPECT_EQ(camera.reopenCount(), 1);
  EXPECT_EQ(r.image.at<unsigned char>(0, 0), 9);
}

TEST(ReconnectingCamera, LossMidRunReopensAndKeepsTheFrameCounterIncreasing) {
  Harness h;
  h.script = {ScriptedCamera::frame(frame(1)), ScriptedCamera::frame(frame(2)),
              ScriptedCamera::disconnected()};
  ReconnectingCamera camera(h.opener(), policy(), h.clock());
  EXPECT_EQ(camera.grab(milliseconds(5)).frame_counter, 1u);
  EXPECT_EQ(camera.grab(milliseconds(5)).frame_counter, 2u);
  h.at(10);
  const GrabResult lost = camera.grab(milliseconds(5));
  EXPECT_EQ(lost.status, GrabStatus::kDisconnected);
  EXPECT_FALSE(camera.connected());
  h.at(109);
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kDisconnected);
  EXPECT_EQ(h.attempts_ms.size(), 1u) << "reopened before the backoff elapsed";
  h.at(110);
  const GrabResult back = camera.grab(milliseconds(5));
  ASSERT_TRUE(back.ok()) << back.message;
  EXPECT_EQ(back.frame_counter, 3u);  // the inner camera restarted at 1
  EXPECT_EQ(h.attempts_ms, (std::vector<std::int64_t>{0, 110}));
  EXPECT_EQ(camera.info().driver, "scripted");
}

TEST(ReconnectingCamera, PassesTheSimulatedTruthOfEachFrameOn) {
  Harness h;
  const SimulatedTruth truth{
      1, geometry::makeTransform(geometry::rotZ(0.1), geometry::Vector3(1, 2, 300)), {}};
  h.script = {ScriptedCamera::simulatedFrame(frame(1), truth), ScriptedCamera::frame(frame(2)),
              ScriptedCamera::disconnected()};
  ReconnectingCamera camera(h.opener(), policy(), h.clock());
  const GrabResult first = camera.grab(milliseconds(5));
  ASSERT_TRUE(first.simulated_truth.has_value());
  EXPECT_EQ(first.simulated_truth->pose_index, 1u);
  EXPECT_TRUE(first.simulated_truth->camera_T_target.isApprox(truth.camera_T_target));
  EXPECT_FALSE(camera.grab(milliseconds(5)).simulated_truth.has_value());
  EXPECT_FALSE(camera.grab(milliseconds(5)).simulated_truth.has_value());  // the loss
  h.at(100);
  const GrabResult back = camera.grab(milliseconds(5));  // reopened: the script starts again
  ASSERT_TRUE(back.ok()) << back.message;
  ASSERT_TRUE(back.simulated_truth.has_value());
  EXPECT_EQ(back.simulated_truth->pose_index, 1u);
}

// A scripted camera that records the flange poses it is given, in a list the test keeps.
class FlangeRecordingCamera : public ScriptedCamera {
 public:
  using Poses = std::vector<std::optional<geometry::Transform>>;
  FlangeRecordingCamera(std::vector<Step> steps, Poses* seen)
      : ScriptedCamera(std::move(steps)), seen_(seen) {}
  void setFlangePose(const std::optional<geometry::Transform>& base_T_flange) override {
    seen_->push_back(base_T_flange);
  }

 private:
  Poses* seen_;
};

TEST(ReconnectingCamera, PassesTheFlangePoseOnAndGivesItToAReopenedCamera) {
  Harness h;
  FlangeRecordingCamera::Poses seen;
  int opened = 0;
  ReconnectingCamera camera(
      [&]() -> std::unique_ptr<Camera> {
        ++opened;
        return std::make_unique<FlangeRecordingCamera>(
            std::vector{ScriptedCamera::frame(frame(1)), ScriptedCamera::disconnected()}, &seen);
      },
      policy(), h.clock());
  EXPECT_TRUE(seen.empty()) << "nothing to pass on at the first open";
  const geometry::Transform p =
      geometry::makeTransform(geometry::rotZ(0.2), geometry::Vector3(1, 2, 3));
  const geometry::Transform q =
      geometry::makeTransform(geometry::rotZ(0.4), geometry::Vector3(4, 5, 6));
  camera.setFlangePose(p);
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_TRUE(seen[0]->isApprox(p));
  EXPECT_TRUE(camera.grab(milliseconds(5)).ok());
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kDisconnected);
  camera.setFlangePose(q);  // while lost: kept for the reopened camera
  EXPECT_EQ(seen.size(), 1u);
  h.at(100);
  EXPECT_TRUE(camera.grab(milliseconds(5)).ok());
  EXPECT_EQ(opened, 2);
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_TRUE(seen[1]->isApprox(q)) << "the reopened camera got the pose before its first grab";
  camera.setFlangePose(std::nullopt);
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_FALSE(seen[2].has_value());
}

TEST(ReconnectingCamera, ConsecutiveTimeoutsCountAsALoss) {
  Harness h;
  h.script = {ScriptedCamera::timeout(), ScriptedCamera::frame(frame(1)), ScriptedCamera::timeout(),
              ScriptedCamera::timeout()};
  ReconnectingCamera camera(h.opener(), policy(), h.clock());
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kTimeout);
  EXPECT_TRUE(camera.grab(milliseconds(5)).ok());  // resets the count
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kTimeout);
  const GrabResult r = camera.grab(milliseconds(5));
  EXPECT_EQ(r.status, GrabStatus::kDisconnected);
  EXPECT_NE(r.message.find("consecutive timeouts"), std::string::npos) << r.message;
  EXPECT_FALSE(camera.connected());
}

TEST(ReconnectingCamera, AnyExceptionOnReopenBecomesAStatusNotAThrow) {
  Harness h;
  h.script = {ScriptedCamera::disconnected()};
  int calls = 0;
  ReconnectingCamera camera(
      [&]() -> std::unique_ptr<Camera> {
        if (calls++ > 0) throw InputError("camera.yaml", 3, "gige.id", "now invalid");
        return std::make_unique<ScriptedCamera>(h.script);
      },
      policy(), h.clock());
  EXPECT_EQ(camera.grab(milliseconds(5)).status, GrabStatus::kDisconnected);
  h.at(100);
  GrabResult r;
  EXPECT_NO_THROW(r = camera.grab(milliseconds(5)));
  EXPECT_EQ(r.status, GrabStatus::kDisconnected);
  EXPECT_NE(r.message.find("now invalid"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace pickcell::camera
