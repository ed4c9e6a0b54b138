// CellController driven as a PLC drives it: command and job written, request_id bumped, the
// result block polled until response_id == request_id. Real RegisterBank, real PickCycle,
// rendered frames; a scripted camera that can fail, recover or hang.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cell/cell_controller.hpp"
#include "cell/pick_cycle.hpp"
#include "support/cell_scene.hpp"

namespace pickcell::cell {
namespace {

using celltest::cycleConfig;
using celltest::failedFrame;
using celltest::okFrame;
using celltest::Plc;
using celltest::Scene;
using celltest::ScriptedFrames;
using geometry::Transform;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

constexpr milliseconds kAnswerTimeout{5000};

bool waitUntil(const std::function<bool()>& condition, milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(milliseconds(2));
  }
  return condition();
}

// What the hooks saw; thread-safe.
struct Recorder {
  std::mutex mutex;
  std::vector<std::pair<CellState, std::string>> statuses;
  std::vector<CycleOutcome> outcomes;
  std::vector<Clock::time_point> watchdogs;

  ControllerHooks hooks(milliseconds watchdog_interval) {
    ControllerHooks h;
    h.watchdog = [this] {
      const std::lock_guard lock(mutex);
      watchdogs.push_back(Clock::now());
    };
    h.status = [this](CellState state, const std::string& text) {
      const std::lock_guard lock(mutex);
      statuses.emplace_back(state, text);
    };
    h.cycle_done = [this](const CycleOutcome& outcome) {
      const std::lock_guard lock(mutex);
      outcomes.push_back(outcome);
    };
    h.watchdog_interval = watchdog_interval;
    return h;
  }
  std::size_t watchdogCount() {
    const std::lock_guard lock(mutex);
    return watchdogs.size();
  }
  std::vector<std::pair<CellState, std::string>> statusCopy() {
    const std::lock_guard lock(mutex);
    return statuses;
  }
  std::vector<CycleOutcome> outcomeCopy() {
    const std::lock_guard lock(mutex);
    return outcomes;
  }
};

RegisterMapOptions fastMap() {
  RegisterMapOptions options;
  options.heartbeat_period_ms = 10;
  return options;
}

ControllerOptions fastOptions() {
  ControllerOptions options;
  options.fault_probe_interval = milliseconds(50);
  options.probe_timeout = milliseconds(50);
  options.hang_timeout = milliseconds(300);
  options.idle_poll = milliseconds(10);
  return options;
}

class CellControllerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new Scene(celltest::makeScene(0.5));
    frame_ = new cv::Mat(scene_->render(scene_->camera_T_work, 21));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete frame_;
    scene_ = nullptr;
    frame_ = nullptr;
  }

  void SetUp() override { frames.setDefault(okFrame(*frame_)); }
  void TearDown() override {
    frames.release();
    if (controller) controller->stop();
  }

  void startController(PickCycleConfig config, ControllerOptions options = fastOptions(),
                       milliseconds watchdog_interval = milliseconds(1000)) {
    cycle = std::make_unique<PickCycle>(std::move(config), frames);
    controller =
        std::make_unique<CellController>(bank, *cycle, recorder.hooks(watchdog_interval), options);
    controller->start();
  }
  void startReady() {
    startController(cycleConfig(*scene_));
    ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
  }
  std::uint16_t heartbeat() const { return plc.read(reg::kHeartbeat); }

  static Scene* scene_;
  static cv::Mat* frame_;

  RegisterBank bank{fastMap()};
  Plc plc{bank};
  ScriptedFrames frames{960, 600};
  Recorder recorder;
  std::unique_ptr<PickCycle> cycle;
  std::unique_ptr<CellController> controller;
};
Scene* CellControllerTest::scene_ = nullptr;
cv::Mat* CellControllerTest::frame_ = nullptr;

TEST_F(CellControllerTest, SuccessSetpointFromTheRegistersMatchesTruth) {
  startReady();
  const std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  const auto block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  ASSERT_EQ(Plc::code(*block), ResultCode::kSuccess);
  const Transform setpoint = plc.setpoint(*block);
  const double mm = geometry::translationDistance(setpoint, scene_->base_T_flange);
  const double deg = geometry::rotationAngleDeg(setpoint, scene_->base_T_flange);
  EXPECT_LT(mm, 0.15);
  EXPECT_LT(deg, 0.015);
  std::printf("[ measured ] 960x600 via float32 registers: setpoint error %.4f mm %.5f deg\n", mm,
              deg);
  EXPECT_EQ((*block)[reg::kResultCommand - reg::kResultBase], 1);
  EXPECT_EQ((*block)[reg::kResultJob - reg::kResultBase], 3);
  EXPECT_GT((*block)[reg::kCycleTimeMs - reg::kResultBase], 0);
  EXPECT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
  EXPECT_EQ(plc.read(reg::kActiveRequestId), id);
  EXPECT_EQ(plc.read(reg::kFaultCode), 0);

  // The hook runs after the answer is visible to the PLC, so wait for it rather than race it.
  ASSERT_TRUE(waitUntil([&] { return !recorder.outcomeCopy().empty(); }, kAnswerTimeout));
  const auto outcomes = recorder.outcomeCopy();
  ASSERT_EQ(outcomes.size(), 1u);
  EXPECT_TRUE(outcomes[0].published);
  EXPECT_EQ(outcomes[0].result.response_id, id);
  const auto statuses = recorder.statusCopy();
  ASSERT_GE(statuses.size(), 2u);
  EXPECT_EQ(statuses.front().first, CellState::kBooting);
  EXPECT_EQ(statuses.back().first, CellState::kReady);
  EXPECT_EQ(statuses.back().second, "ready: 1 job, camera scripted");
}

TEST_F(CellControllerTest, SetpointInScaledIntegersCdabAndRotationVectors) {
  // Another register format end to end: the setpoint must survive encoding and convention.
  RegisterMapOptions map = fastMap();
  map.encoding = ValueEncoding::kScaledInt32;
  map.word_order = WordOrder::kCdab;
  map.pose_convention = geometry::PoseConvention::kXyzMRotvecRad;
  RegisterBank other_bank(map);
  Plc other_plc(other_bank);
  PickCycle other_cycle(cycleConfig(*scene_), frames);
  CellController other(other_bank, other_cycle, ControllerHooks{}, fastOptions());
  other.start();
  const std::uint16_t id = other_plc.send(Command::kLocateAndPick, 3);
  const auto block = other_plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  ASSERT_EQ(Plc::code(*block), ResultCode::kSuccess);
  const Transform setpoint = other_plc.setpoint(*block);
  EXPECT_LT(geometry::translationDistance(setpoint, scene_->base_T_flange), 0.15);
  EXPECT_LT(geometry::rotationAngleDeg(setpoint, scene_->base_T_flange), 0.015);
}

TEST_F(CellControllerTest, ErrorCodesReachThePlc) {
  startReady();
  auto id = plc.send(7, 3);
  auto block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kUnknownCommand);
  id = plc.send(Command::kLocateAndPick, 99);
  block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kUnknownJob);
  // Setpoint registers read 0 for a non-success answer.
  for (int i = 0; i < 12; ++i) EXPECT_EQ((*block)[reg::kSetpoint - reg::kResultBase + i], 0);
  EXPECT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
}

TEST_F(CellControllerTest, RequestWhileBusyIsAnsweredBusyAndTheOldResultNeverShows) {
  startReady();
  frames.hold();
  const int grabs_before = frames.grabs();
  const std::uint16_t first = plc.send(Command::kLocateAndPick, 3);
  ASSERT_TRUE(frames.waitForGrabs(grabs_before + 1, kAnswerTimeout));
  EXPECT_EQ(plc.state(), CellState::kBusy);
  EXPECT_EQ(plc.read(reg::kActiveRequestId), first);
  // In progress: nothing that looks like an answer.
  for (int i = 0; i < 20; ++i) {
    const auto block = plc.resultBlock();
    EXPECT_NE(block[0], first);
    EXPECT_EQ(Plc::code(block), ResultCode::kPending);
    std::this_thread::sleep_for(milliseconds(1));
  }
  const std::uint16_t second = plc.send(Command::kLocateAndPick, 3);
  frames.release();
  // Poll as a PLC would: the first request's result must never appear.
  std::optional<std::vector<std::uint16_t>> answer;
  const auto until = Clock::now() + kAnswerTimeout;
  while (Clock::now() < until) {
    const auto block = plc.resultBlock();
    ASSERT_NE(block[0], first) << "result of a superseded request became visible";
    if (block[0] == second) {
      answer = block;
      break;
    }
  }
  ASSERT_TRUE(answer);
  EXPECT_EQ(Plc::code(*answer), ResultCode::kBusy);
  EXPECT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));

  // The log hook saw the superseded cycle and the busy answer (it runs after the publish).
  ASSERT_TRUE(waitUntil([&] { return recorder.outcomeCopy().size() >= 2; }, kAnswerTimeout));
  const auto outcomes = recorder.outcomeCopy();
  ASSERT_EQ(outcomes.size(), 2u);
  EXPECT_EQ(outcomes[0].result.response_id, first);
  EXPECT_FALSE(outcomes[0].published);
  EXPECT_EQ(outcomes[1].result.response_id, second);
  EXPECT_EQ(outcomes[1].result.code, ResultCode::kBusy);
  EXPECT_TRUE(outcomes[1].published);

  // The busy-answered request is not run again; a new id is served normally.
  std::this_thread::sleep_for(milliseconds(50));
  EXPECT_EQ(recorder.outcomeCopy().size(), 2u);
  const std::uint16_t third = plc.send(Command::kLocateAndPick, 3);
  const auto block = plc.waitAnswer(third, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kSuccess);
}

TEST_F(CellControllerTest, HeartbeatAdvancesWhileHealthyAndStopsWhenTheCycleHangs) {
  startController(cycleConfig(*scene_), fastOptions(), milliseconds(30));
  ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
  const std::uint16_t h0 = heartbeat();
  std::this_thread::sleep_for(milliseconds(200));
  const std::uint16_t h1 = heartbeat();
  EXPECT_GE(static_cast<std::uint16_t>(h1 - h0), 8) << "10 ms period over 200 ms";
  EXPECT_GE(recorder.watchdogCount(), 3u);

  frames.hold();  // the driver never returns
  const int grabs_before = frames.grabs();
  const std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  ASSERT_TRUE(frames.waitForGrabs(grabs_before + 1, kAnswerTimeout));
  std::this_thread::sleep_for(milliseconds(400));  // beyond hang_timeout (300 ms)
  const std::uint16_t h2 = heartbeat();
  const std::size_t w2 = recorder.watchdogCount();
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_EQ(heartbeat(), h2) << "heartbeat must stall while the cycle is hung";
  EXPECT_EQ(recorder.watchdogCount(), w2) << "watchdog must stop while the cycle is hung";
  EXPECT_NE(plc.resultBlock()[0], id);

  frames.release();  // the driver comes back: the cycle finishes, heartbeat resumes
  ASSERT_TRUE(plc.waitAnswer(id, kAnswerTimeout));
  EXPECT_TRUE(waitUntil([&] { return heartbeat() != h2; }, milliseconds(1000)));
}

TEST_F(CellControllerTest, WatchdogIsCalledRegularly) {
  startController(cycleConfig(*scene_), fastOptions(), milliseconds(50));
  ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
  const std::size_t before = recorder.watchdogCount();
  std::this_thread::sleep_for(milliseconds(500));
  std::vector<Clock::time_point> calls;
  {
    const std::lock_guard lock(recorder.mutex);
    calls.assign(recorder.watchdogs.begin() + static_cast<std::ptrdiff_t>(before),
                 recorder.watchdogs.end());
  }
  ASSERT_GE(calls.size(), 7u);
  EXPECT_LE(calls.size(), 12u);
  for (std::size_t i = 1; i < calls.size(); ++i) {
    EXPECT_LT(calls[i] - calls[i - 1], milliseconds(100)) << "gap " << i;
  }
}

TEST_F(CellControllerTest, CameraLossFaultsAndRecovers) {
  startReady();
  frames.setDefault(failedFrame(Frame::Status::kDisconnected, "cable unplugged"));
  std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  auto block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kCameraFault);
  // The answer and the fault state appear together.
  EXPECT_EQ(plc.state(), CellState::kFault);
  EXPECT_EQ(plc.read(reg::kFaultCode), static_cast<std::uint16_t>(ResultCode::kCameraFault));

  // While the camera is gone every request gets a prompt answer, and the heartbeat goes on.
  const std::uint16_t h0 = heartbeat();
  for (int i = 0; i < 3; ++i) {
    const auto sent = Clock::now();
    id = plc.send(Command::kLocateAndPick, 3);
    block = plc.waitAnswer(id, kAnswerTimeout);
    ASSERT_TRUE(block);
    EXPECT_LT(Clock::now() - sent, milliseconds(500));
    EXPECT_EQ(Plc::code(*block), ResultCode::kCameraFault);
    EXPECT_EQ(plc.state(), CellState::kFault);
  }
  std::this_thread::sleep_for(milliseconds(150));
  EXPECT_NE(heartbeat(), h0);
  const int probes = frames.grabs();
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_GE(frames.grabs() - probes, 2) << "the lost camera is probed";

  frames.setDefault(okFrame(*frame_));
  ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
  EXPECT_EQ(plc.read(reg::kFaultCode), 0);
  id = plc.send(Command::kLocateAndPick, 3);
  block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kSuccess);

  const auto statuses = recorder.statusCopy();
  const auto fault = std::find_if(statuses.begin(), statuses.end(),
                                  [](const auto& s) { return s.first == CellState::kFault; });
  ASSERT_NE(fault, statuses.end());
  EXPECT_NE(fault->second.find("camera_fault"), std::string::npos) << fault->second;
  EXPECT_NE(fault->second.find("cable unplugged"), std::string::npos) << fault->second;
  EXPECT_EQ(statuses.back().first, CellState::kReady);
}

TEST_F(CellControllerTest, CameraMissingAtStartBootsIntoFault) {
  frames.setDefault(failedFrame(Frame::Status::kDisconnected, "no device"));
  startController(cycleConfig(*scene_));
  ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kFault; }, kAnswerTimeout));
  EXPECT_EQ(plc.read(reg::kFaultCode), static_cast<std::uint16_t>(ResultCode::kCameraFault));
  frames.setDefault(okFrame(*frame_));
  EXPECT_TRUE(waitUntil([&] { return plc.state() == CellState::kReady; }, kAnswerTimeout));
}

TEST_F(CellControllerTest, WithoutCalibrationPicksAreAnsweredWithoutGrabbingAndHeartbeatRuns) {
  PickCycleConfig config = cycleConfig(*scene_);
  config.calibration.reset();
  startController(config);
  ASSERT_TRUE(waitUntil([&] { return plc.state() == CellState::kFault; }, kAnswerTimeout));
  EXPECT_EQ(plc.read(reg::kFaultCode), static_cast<std::uint16_t>(ResultCode::kCalibrationMissing));
  const std::uint16_t h0 = heartbeat();
  std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  auto block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kCalibrationMissing);
  id = plc.send(Command::kLocateAndPick, 42);
  block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kUnknownJob);
  EXPECT_EQ(plc.state(), CellState::kFault);
  EXPECT_EQ(plc.read(reg::kFaultCode), static_cast<std::uint16_t>(ResultCode::kCalibrationMissing));
  // The start probe grabs once (commissioning needs the camera); the picks never grab.
  EXPECT_EQ(frames.grabs(), 1);
  EXPECT_TRUE(waitUntil([&] { return heartbeat() != h0; }, milliseconds(1000)));
}

TEST_F(CellControllerTest, RequestWrittenBeforeStartIsServed) {
  const std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  startController(cycleConfig(*scene_));
  const auto block = plc.waitAnswer(id, kAnswerTimeout);
  ASSERT_TRUE(block);
  EXPECT_EQ(Plc::code(*block), ResultCode::kSuccess);
}

TEST_F(CellControllerTest, StopDuringACycleFinishesAndPublishesIt) {
  startReady();
  frames.hold();
  const int grabs_before = frames.grabs();
  const std::uint16_t id = plc.send(Command::kLocateAndPick, 3);
  ASSERT_TRUE(frames.waitForGrabs(grabs_before + 1, kAnswerTimeout));
  std::atomic<bool> stopped{false};
  std::thread stopper([&] {
    controller->stop();
    stopped = true;
  });
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_FALSE(stopped.load()) << "stop() must wait for the running cycle";
  EXPECT_FALSE(controller->running());
  frames.release();
  stopper.join();
  EXPECT_TRUE(stopped.load());
  const auto block = plc.resultBlock();
  EXPECT_EQ(block[0], id);
  EXPECT_EQ(Plc::code(block), ResultCode::kSuccess);

  // Stopped: heartbeat frozen, requests no longer served; stop() again is harmless.
  const std::uint16_t h = heartbeat();
  const std::uint16_t late = plc.send(Command::kLocateAndPick, 3);
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(heartbeat(), h);
  EXPECT_NE(plc.resultBlock()[0], late);
  controller->stop();
  controller.reset();  // destructor after stop
}

TEST_F(CellControllerTest, DestructorStopsARunningController) {
  startReady();
  std::this_thread::sleep_for(milliseconds(30));
  const auto started = Clock::now();
  controller.reset();
  EXPECT_LT(Clock::now() - started, milliseconds(500));
  const std::uint16_t h = heartbeat();
  std::this_thread::sleep_for(milliseconds(50));
  EXPECT_EQ(heartbeat(), h);
}

}  // namespace
}  // namespace pickcell::cell
