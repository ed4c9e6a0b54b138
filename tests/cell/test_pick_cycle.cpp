// PickCycle against rendered images of a work target at a known pose: the setpoint against the
// true chain, every result code path, and configuration errors naming their key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "cell/pick_cycle.hpp"
#include "io/errors.hpp"
#include "support/cell_scene.hpp"

namespace pickcell::cell {
namespace {

using celltest::cycleConfig;
using celltest::failedFrame;
using celltest::okFrame;
using celltest::Scene;
using celltest::ScriptedFrames;
using geometry::Transform;

PlcRequest request(std::uint16_t id, std::uint16_t command, std::uint16_t job) {
  PlcRequest r;
  r.generation = id;
  r.request_id = id;
  r.command = command;
  r.job = job;
  // locate-and-pick ignores the robot pose: leave it invalid on purpose.
  r.robot_values.fill(std::numeric_limits<double>::quiet_NaN());
  r.base_T_flange.reset();
  return r;
}

PlcRequest pick(std::uint16_t id, std::uint16_t job = 3) {
  return request(id, static_cast<std::uint16_t>(Command::kLocateAndPick), job);
}

// Full-resolution scene and one rendered frame, shared by the suite (rendering costs ~0.3 s).
class PickCycleTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new Scene(celltest::makeScene(1.0));
    frame_ = new cv::Mat(scene_->render(scene_->camera_T_work, 11));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete frame_;
    scene_ = nullptr;
    frame_ = nullptr;
  }

  const Scene& scene() const { return *scene_; }
  ScriptedFrames frames{1920, 1200};

  void SetUp() override { frames.setDefault(okFrame(*frame_)); }

  static Scene* scene_;
  static cv::Mat* frame_;
};
Scene* PickCycleTest::scene_ = nullptr;
cv::Mat* PickCycleTest::frame_ = nullptr;

TEST_F(PickCycleTest, SetpointMatchesTrueChain) {
  PickCycle cycle(cycleConfig(scene()), frames);
  const CycleOutcome out = cycle.run(pick(7));
  ASSERT_EQ(out.result.code, ResultCode::kSuccess) << out.detail;
  EXPECT_EQ(out.result.response_id, 7);
  EXPECT_EQ(out.result.generation, 7u);
  EXPECT_EQ(out.result.command, 1);
  EXPECT_EQ(out.result.job, 3);
  const double mm = geometry::translationDistance(out.result.base_T_flange, scene().base_T_flange);
  const double deg = geometry::rotationAngleDeg(out.result.base_T_flange, scene().base_T_flange);
  EXPECT_LT(mm, 0.1);
  EXPECT_LT(deg, 0.01);
  // The PnP pose alone, too: the chain must not hide a compensating error.
  EXPECT_LT(geometry::translationDistance(out.camera_T_work, scene().camera_T_work), 0.1);
  EXPECT_GT(out.result.reprojection_rms_px, 0.0);
  EXPECT_LT(out.result.reprojection_rms_px, 0.3);
  EXPECT_GT(out.detect_ms, 0.0);
  EXPECT_GT(out.pnp_ms, 0.0);
  EXPECT_GE(out.result.cycle_time_ms + 1.0, out.grab_ms + out.detect_ms + out.pnp_ms);
  std::printf(
      "[ measured ] 1920x1200 setpoint error %.4f mm %.5f deg, rms %.3f px, "
      "detect %.1f ms, pnp %.1f ms, cycle %u ms\n",
      mm, deg, out.result.reprojection_rms_px, out.detect_ms, out.pnp_ms, out.result.cycle_time_ms);
}

TEST_F(PickCycleTest, SetpointFollowsTheGraspAndThePose) {
  // A second pose and a second job with another grasp: the answer must follow both.
  const Transform camera_T_work = Scene::workPose(950, -20, 15, -25, scene().target);
  frames.push(okFrame(scene().render(camera_T_work, 12)));
  PickCycleConfig config = cycleConfig(scene());
  Job other = config.jobs[0];
  other.id = 9;
  other.work_T_flange = scene().graspFor(camera_T_work, 120, -15);
  config.jobs.push_back(other);
  PickCycle cycle(config, frames);
  const CycleOutcome out = cycle.run(pick(1, 9));
  ASSERT_EQ(out.result.code, ResultCode::kSuccess) << out.detail;
  const Transform truth = scene().base_T_camera * camera_T_work * other.work_T_flange;
  const double mm = geometry::translationDistance(out.result.base_T_flange, truth);
  const double deg = geometry::rotationAngleDeg(out.result.base_T_flange, truth);
  EXPECT_LT(mm, 0.1);
  EXPECT_LT(deg, 0.01);
  std::printf("[ measured ] 1920x1200 second pose: setpoint error %.4f mm %.5f deg\n", mm, deg);
}

TEST_F(PickCycleTest, UnknownCommandBeforeAnythingElse) {
  PickCycle cycle(cycleConfig(scene()), frames);
  for (std::uint16_t command : {0, 2, 77}) {
    const CycleOutcome out = cycle.run(request(1, command, 3));
    EXPECT_EQ(out.result.code, ResultCode::kUnknownCommand) << command;
    EXPECT_NE(out.detail.find(std::to_string(command)), std::string::npos) << out.detail;
  }
  EXPECT_EQ(frames.grabs(), 0);
}

TEST_F(PickCycleTest, UnknownJob) {
  PickCycle cycle(cycleConfig(scene()), frames);
  const CycleOutcome out = cycle.run(pick(1, 4));
  EXPECT_EQ(out.result.code, ResultCode::kUnknownJob);
  EXPECT_NE(out.detail.find("job 4"), std::string::npos) << out.detail;
  EXPECT_EQ(frames.grabs(), 0);
}

TEST_F(PickCycleTest, CalibrationMissingAnswersWithoutGrabbing) {
  PickCycleConfig config = cycleConfig(scene());
  config.calibration.reset();
  PickCycle cycle(config, frames);
  EXPECT_FALSE(cycle.hasCalibration());
  EXPECT_EQ(cycle.run(pick(1)).result.code, ResultCode::kCalibrationMissing);
  // Command and job are still checked first.
  EXPECT_EQ(cycle.run(pick(2, 4)).result.code, ResultCode::kUnknownJob);
  EXPECT_EQ(frames.grabs(), 0);
}

TEST_F(PickCycleTest, CalibrationForAnotherImageSize) {
  // Known source size: refused at construction.
  ScriptedFrames small(960, 600);
  try {
    PickCycle cycle(cycleConfig(scene()), small);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "calibration.camera");
    EXPECT_NE(std::string(e.what()).find("1920x1200"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("960x600"), std::string::npos) << e.what();
  }
  // Unknown source size: each frame is checked.
  ScriptedFrames unknown(0, 0);
  unknown.setDefault(okFrame(cv::Mat(600, 960, CV_8UC1, cv::Scalar(100))));
  PickCycle cycle(cycleConfig(scene()), unknown);
  const CycleOutcome out = cycle.run(pick(1));
  EXPECT_EQ(out.result.code, ResultCode::kCalibrationMissing);
  EXPECT_NE(out.detail.find("960x600"), std::string::npos) << out.detail;
}

TEST_F(PickCycleTest, CameraFaultCarriesTheDriverMessage) {
  PickCycle cycle(cycleConfig(scene()), frames);
  frames.push(failedFrame(Frame::Status::kDisconnected, "gige 10.0.0.5: link down"));
  frames.push(failedFrame(Frame::Status::kTimeout, "no frame in 500 ms"));
  frames.push(okFrame(cv::Mat()));
  CycleOutcome out = cycle.run(pick(1));
  EXPECT_EQ(out.result.code, ResultCode::kCameraFault);
  EXPECT_NE(out.detail.find("link down"), std::string::npos) << out.detail;
  out = cycle.run(pick(2));
  EXPECT_EQ(out.result.code, ResultCode::kCameraFault);
  EXPECT_NE(out.detail.find("timeout"), std::string::npos) << out.detail;
  EXPECT_EQ(cycle.run(pick(3)).result.code, ResultCode::kCameraFault);  // empty image
  EXPECT_EQ(cycle.run(pick(4)).result.code, ResultCode::kSuccess);      // back
}

TEST_F(PickCycleTest, TargetNotFoundOnBlankImage) {
  PickCycle cycle(cycleConfig(scene()), frames);
  frames.push(okFrame(scene().blank(5)));
  const CycleOutcome out = cycle.run(pick(1));
  EXPECT_EQ(out.result.code, ResultCode::kTargetNotFound);
  EXPECT_NE(out.detail.find("not found"), std::string::npos) << out.detail;
  EXPECT_TRUE(out.result.base_T_flange.isApprox(Transform::Identity()));
}

TEST_F(PickCycleTest, OutsideWorkspaceGivesNoSetpoint) {
  PickCycleConfig config = cycleConfig(scene());
  const Eigen::Vector3d p = scene().base_T_flange.translation();
  // A box just missing the true origin along z, then one just containing it.
  config.workspace.min_mm = p - Eigen::Vector3d(100, 100, 100);
  config.workspace.max_mm = p + Eigen::Vector3d(100, 100, -1);
  {
    PickCycle cycle(config, frames);
    const CycleOutcome out = cycle.run(pick(1));
    EXPECT_EQ(out.result.code, ResultCode::kOutsideWorkspace);
    EXPECT_TRUE(out.result.base_T_flange.isApprox(Transform::Identity()));
    EXPECT_NE(out.detail.find("outside"), std::string::npos) << out.detail;
  }
  config.workspace.max_mm = p + Eigen::Vector3d(100, 100, 1);
  PickCycle cycle(config, frames);
  EXPECT_EQ(cycle.run(pick(2)).result.code, ResultCode::kSuccess);
}

TEST_F(PickCycleTest, TiltLimitAroundTheTrueTilt) {
  // The grasp tilts the flange 8 deg from straight down.
  PickCycleConfig config = cycleConfig(scene());
  config.workspace.max_tilt_deg = 7.5;
  {
    PickCycle cycle(config, frames);
    const CycleOutcome out = cycle.run(pick(1));
    EXPECT_EQ(out.result.code, ResultCode::kTiltLimit);
    EXPECT_NE(out.detail.find("8.0 deg"), std::string::npos) << out.detail;
    EXPECT_TRUE(out.result.base_T_flange.isApprox(Transform::Identity()));
  }
  config.workspace.max_tilt_deg = 8.5;
  {
    PickCycle cycle(config, frames);
    EXPECT_EQ(cycle.run(pick(2)).result.code, ResultCode::kSuccess);
  }
  // tool_down is a direction of any length: pointing up, the same grasp is 172 deg off.
  config.workspace.max_tilt_deg = 90;
  config.workspace.tool_down = Eigen::Vector3d(0, 0, 5);
  PickCycle cycle(config, frames);
  EXPECT_EQ(cycle.run(pick(3)).result.code, ResultCode::kTiltLimit);
}

TEST_F(PickCycleTest, PoorDetectionWithWrongIntrinsics) {
  // A calibration for another lens (barrel k1 -0.1 taken for strong pincushion) cannot fit the
  // image; leaving the distortion out alone gives only ~0.3 px here, the board being central.
  PickCycleConfig config = cycleConfig(scene());
  config.calibration->camera.distortion = {0.6, 0.5, 0, 0, 0};
  PickCycle cycle(config, frames);
  const CycleOutcome out = cycle.run(pick(1));
  EXPECT_EQ(out.result.code, ResultCode::kPoorDetection);
  EXPECT_GT(out.result.reprojection_rms_px, config.max_reprojection_rms_px);
  EXPECT_NE(out.detail.find("exceeds the limit"), std::string::npos) << out.detail;
  EXPECT_TRUE(out.result.base_T_flange.isApprox(Transform::Identity()));
  std::printf("[ measured ] rms with the wrong lens model: %.2f px\n",
              out.result.reprojection_rms_px);
}

TEST_F(PickCycleTest, PoorDetectionThresholdIsTheConfiguredOne) {
  PickCycleConfig config = cycleConfig(scene());
  PickCycle good(config, frames);
  const double rms = good.run(pick(1)).result.reprojection_rms_px;
  config.max_reprojection_rms_px = rms * 0.9;
  PickCycle strict(config, frames);
  EXPECT_EQ(strict.run(pick(2)).result.code, ResultCode::kPoorDetection);
}

TEST_F(PickCycleTest, ProbeCamera) {
  PickCycle cycle(cycleConfig(scene()), frames);
  std::string message;
  EXPECT_TRUE(cycle.probeCamera(std::chrono::milliseconds(100), &message));
  EXPECT_TRUE(message.empty());
  frames.push(failedFrame(Frame::Status::kDisconnected, "unplugged"));
  EXPECT_FALSE(cycle.probeCamera(std::chrono::milliseconds(100), &message));
  EXPECT_NE(message.find("unplugged"), std::string::npos) << message;
}

// ---- configuration errors ----

std::string keyOfError(const PickCycleConfig& config, FrameSource& frames) {
  try {
    PickCycle cycle(config, frames);
  } catch (const InputError& e) {
    return e.key();
  }
  return "(accepted)";
}

TEST_F(PickCycleTest, ConfigErrorsNameTheKey) {
  const PickCycleConfig good = cycleConfig(scene());
  EXPECT_EQ(keyOfError(good, frames), "(accepted)");

  PickCycleConfig c = good;
  c.jobs.clear();
  EXPECT_EQ(keyOfError(c, frames), "jobs");

  c = good;
  c.jobs.push_back(c.jobs[0]);
  EXPECT_EQ(keyOfError(c, frames), "jobs[1].id");

  c = good;
  c.jobs[0].target.spacing_mm = 0;
  EXPECT_EQ(keyOfError(c, frames), "jobs[0].target");

  c = good;
  c.jobs[0].target.diameter_mm = 50;  // circles overlapping
  EXPECT_EQ(keyOfError(c, frames), "jobs[0].target");

  c = good;
  c.jobs[0].work_T_flange.matrix()(0, 0) = 2;
  EXPECT_EQ(keyOfError(c, frames), "jobs[0].work_T_flange");

  c = good;
  c.calibration->camera.fx = 0;
  EXPECT_EQ(keyOfError(c, frames), "calibration.camera");

  c = good;
  c.calibration->base_T_camera.matrix()(3, 3) = 0;
  EXPECT_EQ(keyOfError(c, frames), "calibration.base_T_camera");
}

TEST_F(PickCycleTest, WorkspaceAndCycleErrorsNameTheYamlKeys) {
  // The same keys and rules as the daemon's YAML (pickcelld.yaml `workspace:` and `cycle:`).
  const PickCycleConfig good = cycleConfig(scene());
  PickCycleConfig c = good;
  c.workspace.min_mm.x() = c.workspace.max_mm.x();
  EXPECT_EQ(keyOfError(c, frames), "workspace.max");

  c = good;
  c.workspace.min_mm.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(keyOfError(c, frames), "workspace.min");

  c = good;
  c.workspace.max_tilt_deg = -1;
  EXPECT_EQ(keyOfError(c, frames), "workspace.max_tilt_deg");

  c = good;
  c.workspace.max_tilt_deg = 0;  // as the daemon's YAML check: 0 < deg <= 180
  EXPECT_EQ(keyOfError(c, frames), "workspace.max_tilt_deg");

  c = good;
  c.workspace.tool_down = Eigen::Vector3d::Zero();
  EXPECT_EQ(keyOfError(c, frames), "workspace.tool_down");

  c = good;
  c.grab_timeout = std::chrono::milliseconds(0);
  EXPECT_EQ(keyOfError(c, frames), "cycle.grab_timeout_ms");

  c = good;
  c.max_reprojection_rms_px = 0;
  EXPECT_EQ(keyOfError(c, frames), "cycle.max_reprojection_rms_px");
}

TEST_F(PickCycleTest, ConfigErrorNamesTheFile) {
  PickCycleConfig c = cycleConfig(scene());
  c.source = "/etc/pickcell/pickcelld.yaml";
  c.jobs.push_back(c.jobs[0]);
  try {
    PickCycle cycle(c, frames);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "/etc/pickcell/pickcelld.yaml");
    EXPECT_NE(std::string(e.what()).find("used twice"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pickcell::cell
