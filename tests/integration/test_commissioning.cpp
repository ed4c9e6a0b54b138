// Commissioning from the PLC (register map version 3) against the real pickcelld process: a
// PLC written with pymodbus (pymodbus_commission.py, spoken to line by line) captures the flange
// board of the simulated robot, solves, accepts; the test checks the accepted file against the
// simulated cell's truth, that the daemon stays responsive during a solve, that every misuse gets
// its code and changes nothing, and that a cell without a calibration is commissioned into
// service. The kill -9 tests are in test_commissioning_kill.cpp.
#include "commissioning_plc.hpp"

namespace pickcell::integration {
namespace {

TEST(Commissioning, FullCommissioningIsWithinTheTruth) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = startConfig(dir.path(), port);
  const fs::path state = dir / "state";
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  PyPlc plc(port, dir.path());
  ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
  const Fields s = plc.waitStarted();
  ASSERT_EQ(num(s, "state"), 1) << describe(s) << daemon.log();
  EXPECT_EQ(num(s, "map_version"), cell::kRegisterMapVersion);
  Fields c = plc.comm();
  EXPECT_EQ(num(c, "source"), 1) << describe(c);  // the configuration's file
  EXPECT_EQ(num(c, "solve_state"), 0) << describe(c);

  ASSERT_EQ(code(plc.request(kClear, 0)), 0);
  const CaptureRun run = captureFollowingPlan(plc, 60);
  ASSERT_TRUE(run.stopped.empty()) << describe(run.stopped) << daemon.log();
  std::cout << "captures: " << run.recorded << " recorded, " << run.not_found
            << " not found, mean " << mean(run.ms) << " ms, max "
            << *std::max_element(run.ms.begin(), run.ms.end()) << " ms\n";
  EXPECT_GE(run.recorded, 55) << "the plan ran out: " << run.not_found << " poses not found";
  c = plc.comm();
  EXPECT_EQ(num(c, "sample_count"), run.recorded);
  EXPECT_EQ(posesRows(state / "capture"), run.recorded);

  // Solve in the background: answered at once, and the cell keeps serving meanwhile.
  const Fields solve = plc.request(kSolve, 0);
  ASSERT_EQ(code(solve), 0) << describe(solve);
  EXPECT_LT(num(solve, "wait_ms"), 1000) << "solve must be answered at once";
  const double beat0 = num(plc.status(), "heartbeat");
  EXPECT_EQ(num(plc.comm(), "solve_state"), 1);
  EXPECT_EQ(num(plc.comm(), "source"), 1) << "the configuration's calibration is still active";
  {
    SCOPED_TRACE("pick during the solve, with the configuration's calibration");
    expectPickMatchesTruth(plc, config_file, 1, 0.2, 0.02);
  }
  const Fields capture_busy = plc.request(kCapture, 0, {420, 20, 300, 180, 0, 0});
  EXPECT_EQ(code(capture_busy), rc(cell::ResultCode::kBusy)) << describe(capture_busy);
  const Fields accept_busy = plc.request(kAccept, 0);
  EXPECT_EQ(code(accept_busy), rc(cell::ResultCode::kBusy)) << describe(accept_busy);
  const Fields solve_busy = plc.request(kSolve, 0);
  EXPECT_EQ(code(solve_busy), rc(cell::ResultCode::kBusy)) << describe(solve_busy);
  const Fields clear_busy = plc.request(kClear, 0);
  EXPECT_EQ(code(clear_busy), rc(cell::ResultCode::kBusy)) << describe(clear_busy);
  const Fields rollback_busy = plc.request(kRollback, 0);
  EXPECT_EQ(code(rollback_busy), rc(cell::ResultCode::kBusy)) << describe(rollback_busy);
  EXPECT_EQ(num(plc.comm(), "sample_count"), run.recorded);
  EXPECT_EQ(posesRows(state / "capture"), run.recorded);
  // All of the above happened while the solve ran.
  EXPECT_EQ(num(plc.comm(), "solve_state"), 1) << "the solve ended too early to check busy";
  EXPECT_EQ(num(plc.status(), "state"), 1);
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_NE(num(plc.status(), "heartbeat"), beat0) << "heartbeat stalled during the solve";

  c = plc.call("wait_solve 120", milliseconds(130000));
  ASSERT_EQ(num(c, "solve_state"), 2) << describe(c) << daemon.log();
  std::cout << "solve: " << num(c, "waited_ms") << " ms after the checks, heartbeat max gap "
            << num(c, "max_beat_gap_ms") << " ms; " << describe(c) << "\n";
  EXPECT_LT(num(c, "max_beat_gap_ms"), 500) << "heartbeat stalled during the solve";
  EXPECT_EQ(num(c, "solve_count"), 1);
  EXPECT_EQ(num(c, "verdict"), 0) << describe(c) << daemon.log();
  EXPECT_EQ(num(c, "used") + num(c, "outliers"), run.recorded);
  EXPECT_EQ(num(c, "outliers"), 0);
  EXPECT_GT(num(c, "rms_px"), 0.0);
  EXPECT_LT(num(c, "rms_px"), 0.5);
  EXPECT_GT(num(c, "sigma_mm"), 0.0);
  EXPECT_LT(num(c, "sigma_mm"), 0.1);
  EXPECT_GT(num(c, "sigma_deg"), 0.0);
  EXPECT_LT(num(c, "sigma_deg"), 0.01);
  EXPECT_GT(num(c, "predicted_mm"), 0.0);
  EXPECT_LT(num(c, "predicted_mm"), 0.5);
  EXPECT_EQ(num(c, "source"), 1) << "a solve activates nothing";
  EXPECT_FALSE(fs::exists(state / "calibration.yaml"));
  // The solve's report waits beside the state; accept puts it into service with the calibration.
  EXPECT_TRUE(fs::exists(state / "calibration-report.pending" / "index.html")) << daemon.log();
  EXPECT_FALSE(fs::exists(state / "calibration-report"));

  const Fields accept = plc.request(kAccept, 0);
  ASSERT_EQ(code(accept), 0) << describe(accept) << daemon.log();
  EXPECT_EQ(num(plc.comm(), "source"), 2);
  EXPECT_FALSE(fs::exists(state / "calibration-report.pending"));
  const std::string report = readText(state / "calibration-report" / "index.html");
  EXPECT_NE(report.find("<svg"), std::string::npos) << "no figure in the accepted report";

  const calibration::CalibrationRecord record =
      calibration::readCalibrationFile(state / "calibration.yaml");
  const geometry::Transform truth = truthCamera(config_file);
  const double error_mm = geometry::translationDistance(record.robot_T_camera, truth);
  const double error_deg = geometry::rotationAngleDeg(record.robot_T_camera, truth);
  std::cout << "accepted base_T_camera vs truth: " << error_mm << " mm, " << error_deg
            << " deg (calib_sigma " << num(c, "sigma_mm") << " mm " << num(c, "sigma_deg")
            << " deg)\n";
  const Eigen::Vector3d in_camera = (truth.inverse() * record.robot_T_camera).translation();
  std::cout << "  error in the camera frame: " << in_camera.transpose() << " mm; lens fx "
            << record.camera.fx << " fy " << record.camera.fy << " cx " << record.camera.cx
            << " cy " << record.camera.cy << "\n";
  RecordProperty("error_mm", std::to_string(error_mm));
  RecordProperty("error_deg", std::to_string(error_deg));
  EXPECT_LT(error_mm, 0.1);
  EXPECT_LT(error_deg, 0.01);
  EXPECT_EQ(record.mount, calibration::Mount::kEyeToHand);
  EXPECT_EQ(record.used, static_cast<int>(num(c, "used")));

  // Picks go on, now with the accepted calibration.
  for (std::uint16_t job : {1, 2, 1}) {
    SCOPED_TRACE("pick with the accepted calibration, job " + std::to_string(job));
    expectPickMatchesTruth(plc, config_file, job, 0.2, 0.02);
  }
  // check_pose with the accepted calibration (it holds the board's flange_T_target): the
  // camera's view of the flange agrees with robot_* to within the robot's noise.
  {
    const Fields r = plc.request(kCheckPose, 0, run.last_pose);
    EXPECT_EQ(code(r), 0) << describe(r);
    const Fields after = plc.comm();
    EXPECT_GT(num(after, "check_mm"), 0.0) << describe(after);
    EXPECT_LT(num(after, "check_mm"), 0.5) << describe(after);
    EXPECT_LT(num(after, "check_deg"), 0.1) << describe(after);
    EXPECT_EQ(num(after, "drift_warning"), 0) << describe(after);
    std::cout << "check_pose: " << num(after, "check_mm") << " mm " << num(after, "check_deg")
              << " deg\n";
  }
  // The result is accepted once.
  EXPECT_EQ(code(plc.request(kAccept, 0)), rc(cell::ResultCode::kNothingToAccept));

  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
  const std::string log = daemon.log();
  EXPECT_NE(log.find("solve done"), std::string::npos) << log;
  EXPECT_NE(log.find("accepted calibration"), std::string::npos) << log;
  EXPECT_EQ(log.find("Z error "), std::string::npos) << "an error was logged:\n" << log;
}

//

TEST(Commissioning, MisuseGetsItsCodeAndChangesNothing) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const fs::path state = dir / "state";
  const int port = freePort();
  const fs::path config_file = startConfig(dir.path(), port);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  PyPlc plc(port, dir.path());
  ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
  ASSERT_EQ(num(plc.waitStarted(), "state"), 1) << daemon.log();

  // A misuse: answered with its code, the state files unchanged, the cell still ready.
  const auto misuse = [&](const std::string& what, std::uint16_t command, std::uint16_t job,
                          const std::vector<double>& pose, cell::ResultCode expected) {
    SCOPED_TRACE(what);
    const Files before = snapshotFiles(state);
    const Fields comm_before = plc.comm();
    const Fields r = plc.request(command, job, pose);
    EXPECT_EQ(code(r), rc(expected)) << describe(r) << "\n" << daemon.log();
    EXPECT_EQ(num(r, "command"), command);
    EXPECT_EQ(snapshotFiles(state), before) << "state files changed";
    const Fields comm_after = plc.comm();
    EXPECT_EQ(comm_after.at("sample_count"), comm_before.at("sample_count"));
    EXPECT_EQ(comm_after.at("source"), comm_before.at("source"));
    EXPECT_EQ(comm_after.at("solve_count"), comm_before.at("solve_count"));
    EXPECT_EQ(num(plc.status(), "state"), 1) << "the cell left ready";
  };
  const std::vector<double> none;

  ASSERT_TRUE(fs::exists(state / "capture" / "poses.csv")) << "the capture set exists at start";
  misuse("accept with nothing solved", kAccept, 0, none, cell::ResultCode::kNothingToAccept);
  misuse("accept_override with nothing solved", kAcceptOverride, 0, none,
         cell::ResultCode::kNothingToAccept);
  misuse("rollback without a previous", kRollback, 0, none, cell::ResultCode::kNothingToAccept);
  misuse("solve of an empty set", kSolve, 0, none, cell::ResultCode::kTooFewSamples);

  const CaptureRun run = captureFollowingPlan(plc, 3);
  ASSERT_EQ(run.recorded, 3) << describe(run.stopped);
  ASSERT_EQ(run.last_pose.size(), 6u);
  misuse("capture at the previous capture's pose", kCapture, 0, run.last_pose,
         cell::ResultCode::kDuplicatePose);
  misuse("solve with fewer than min_samples", kSolve, 0, none, cell::ResultCode::kTooFewSamples);
  EXPECT_EQ(num(plc.comm(), "solve_state"), 0);
  misuse("capture with NaN in robot_x", kCapture, 0,
         {std::nan(""), 0, 300, 180, 0, 0}, cell::ResultCode::kInvalidRobotPose);
  misuse("capture with inf in robot_yaw", kCapture, 0,
         {420, 0, 300, 180, 0, INFINITY}, cell::ResultCode::kInvalidRobotPose);
  misuse("teach_grasp of an unknown job", kTeachGrasp, 99, run.last_pose,
         cell::ResultCode::kUnknownJob);
  misuse("capture with the board outside the view", kCapture, 0, {1500, 900, 300, 180, 0, 0},
         cell::ResultCode::kTargetNotFound);
  {
    std::vector<double> turned = run.last_pose;  // the board faces away from the camera
    turned[3] += 180;
    misuse("capture with the board turned away", kCapture, 0, turned,
           cell::ResultCode::kTargetNotFound);
  }
  misuse("unknown command", 10, 0, none, cell::ResultCode::kUnknownCommand);
  EXPECT_EQ(num(plc.comm(), "sample_count"), 3);

  // A solve whose verdict is not ok: 15 views at one height, turned by a few degrees only.
  ASSERT_EQ(code(plc.request(kClear, 0)), 0);
  const std::vector<double> base = values(plc.comm(), "next_pose");
  ASSERT_EQ(base.size(), 6u);
  for (int k = 0; k < 15; ++k) {
    std::vector<double> pose = base;
    pose[0] += 10.0 * (k % 5 - 2);
    pose[1] += 10.0 * (k / 5 - 1);
    pose[3] += 3.0 * (k % 3 - 1);
    pose[4] += 3.0 * ((k / 3) % 3 - 1);
    pose[5] += 2.0 * (k % 2);
    const Fields r = plc.request(kCapture, 0, pose);
    ASSERT_EQ(code(r), 0) << "capture " << k << ": " << describe(r) << daemon.log();
  }
  ASSERT_EQ(code(plc.request(kSolve, 0)), 0);
  const Fields solved = plc.call("wait_solve 60", milliseconds(70000));
  ASSERT_EQ(num(solved, "solve_state"), 2) << describe(solved);
  std::cout << "narrow set: " << describe(solved) << "\n";
  EXPECT_NE(num(solved, "verdict"), 0) << describe(solved);
  EXPECT_GT(num(solved, "used"), 0) << "the solve must succeed for this check" << daemon.log();
  misuse("accept of a verdict that is not ok", kAccept, 0, none, cell::ResultCode::kVerdictNotOk);
  // job keeps its value from the last pick: accept must not read it as an override.
  ASSERT_EQ(code(plc.request(kLocate, 1)), 0);
  misuse("accept with job 1 left from a pick", kAccept, 1, none, cell::ResultCode::kVerdictNotOk);
  EXPECT_FALSE(fs::exists(state / "calibration.yaml"));
  {
    const Fields r = plc.request(kAcceptOverride, 0);
    ASSERT_EQ(code(r), 0) << describe(r) << daemon.log();
    EXPECT_TRUE(fs::exists(state / "calibration.yaml"));
    EXPECT_EQ(num(plc.comm(), "source"), 2);
    EXPECT_NE(daemon.log().find("verdict overridden"), std::string::npos);
  }
  misuse("accept_override of an accepted result", kAcceptOverride, 0, none,
         cell::ResultCode::kNothingToAccept);
  // Rollback after the first accept: the configuration's calibration, in service before it.
  {
    const Fields r = plc.request(kRollback, 0);
    ASSERT_EQ(code(r), 0) << describe(r) << daemon.log();
    EXPECT_EQ(num(plc.comm(), "source"), 1) << describe(plc.comm());
  }
  // The daemon keeps answering: heartbeat and a pick (with the shipped, exact calibration).
  const double beat = num(plc.status(), "heartbeat");
  expectPickMatchesTruth(plc, config_file, 1, 0.2, 0.02);
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_NE(num(plc.status(), "heartbeat"), beat);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();

  // After a restart the configuration's calibration is still the one in service, and the
  // accepted one waits for a rollback.
  Process again(daemonArgs(config_file), dir / "daemon-again.log");
  PyPlc plc_again(port, dir.path(), "pyplc-again");
  ASSERT_TRUE(plc_again.connected()) << again.log() << plc_again.stderrText();
  ASSERT_EQ(num(plc_again.waitStarted(), "state"), 1) << again.log();
  EXPECT_EQ(num(plc_again.comm(), "source"), 1) << again.log();
  ASSERT_EQ(code(plc_again.request(kRollback, 0)), 0) << again.log();
  EXPECT_EQ(num(plc_again.comm(), "source"), 2);
  again.signal(SIGTERM);
  EXPECT_EQ(again.wait(milliseconds(10000)), 0) << again.log();
}

// The shipped sim-calibration.yaml is the simulated cell's truth, the camera and the board on the
// flange: check_pose before any commissioning agrees with robot_* to within the robot's noise.
// A check_pose that fails then leaves no check to read.
TEST(Commissioning, TheShippedCalibrationPassesCheckPoseBeforeCommissioning) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = startConfig(dir.path(), port);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  PyPlc plc(port, dir.path());
  ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
  ASSERT_EQ(num(plc.waitStarted(), "state"), 1) << daemon.log();
  const Fields start = plc.comm();
  ASSERT_EQ(num(start, "source"), 1) << describe(start);
  EXPECT_EQ(num(start, "check_mm"), -1.0) << "no check yet: " << describe(start);
  const std::vector<double> planned = values(start, "next_pose");  // the whole board in view
  ASSERT_EQ(planned.size(), 6u) << describe(start);
  for (const auto& [dx, dy] : {std::pair{0.0, 0.0}, {20.0, 0.0}, {0.0, -20.0}}) {
    std::vector<double> pose = planned;
    pose[0] += dx;
    pose[1] += dy;
    const Fields r = plc.request(kCheckPose, 0, pose);
    ASSERT_EQ(code(r), 0) << describe(r) << daemon.log();
    const Fields c = plc.comm();
    std::cout << "check_pose on the shipped calibration at" << poseText(pose) << ": "
              << num(c, "check_mm") << " mm " << num(c, "check_deg") << " deg\n";
    EXPECT_GE(num(c, "check_mm"), 0.0) << describe(c);
    EXPECT_LT(num(c, "check_mm"), 0.5) << describe(c);  // drift_warning_mm
    EXPECT_LT(num(c, "check_deg"), 0.1) << describe(c);
    EXPECT_EQ(num(c, "drift_warning"), 0) << describe(c);
  }
  const Fields lost = plc.request(kCheckPose, 0, {1500, 900, 300, 180, 0, 0});
  ASSERT_EQ(code(lost), rc(cell::ResultCode::kTargetNotFound)) << describe(lost);
  const Fields after = plc.comm();
  EXPECT_EQ(num(after, "check_mm"), -1.0) << "a stale check is shown: " << describe(after);
  EXPECT_EQ(num(after, "check_deg"), -1.0) << describe(after);
  EXPECT_EQ(num(after, "drift_warning"), 0) << describe(after);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

TEST(Commissioning, WithoutTheCommissioningSectionCaptureIsNotConfigured) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const fs::path state = dir / "state";
  const int port = freePort();
  const fs::path config_file =
      startConfig(dir.path(), port, "\ncommissioning:\n[\\s\\S]*?\nmodbus:\n", "\nmodbus:\n");
  ASSERT_EQ(readText(config_file).find("commissioning:\n"), std::string::npos);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  PyPlc plc(port, dir.path());
  ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
  ASSERT_EQ(num(plc.waitStarted(), "state"), 1) << daemon.log();
  EXPECT_NE(daemon.log().find("commissioning: not configured"), std::string::npos)
      << daemon.log();
  const Fields c = plc.comm();
  EXPECT_EQ(num(c, "next_index"), 65535) << describe(c);
  for (const std::uint16_t command : {kCapture, kSolve, kClear}) {
    SCOPED_TRACE("command " + std::to_string(command));
    const Files before = snapshotFiles(state);
    const Fields r = plc.request(command, 0, {420, 20, 300, 180, 0, 0});
    EXPECT_EQ(code(r), rc(cell::ResultCode::kNotConfigured)) << describe(r);
    EXPECT_EQ(snapshotFiles(state), before);
    EXPECT_EQ(num(plc.comm(), "sample_count"), 0);
  }
  // accept and rollback still work without it: here there is nothing to take.
  EXPECT_EQ(code(plc.request(kAccept, 0)), rc(cell::ResultCode::kNothingToAccept));
  EXPECT_EQ(code(plc.request(kAcceptOverride, 0)), rc(cell::ResultCode::kNothingToAccept));
  EXPECT_EQ(code(plc.request(kRollback, 0)), rc(cell::ResultCode::kNothingToAccept));
  expectPickMatchesTruth(plc, config_file, 1, 0.2, 0.02);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

// ---------------------------------------------------------------------------------------------

TEST(Commissioning, NoCalibrationStartsAndAcceptsCommissioning) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const fs::path state = dir / "state";
  const int port = freePort();
  const fs::path config_file =
      startConfig(dir.path(), port, "\ncalibration: sim-calibration.yaml\n", "\n");
  ASSERT_EQ(readText(config_file).find("\ncalibration:"), std::string::npos);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  PyPlc plc(port, dir.path());
  ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
  const Fields s = plc.waitStarted();
  EXPECT_EQ(num(s, "state"), 3) << describe(s) << daemon.log();
  EXPECT_EQ(num(s, "fault_code"), rc(cell::ResultCode::kCalibrationMissing)) << describe(s);
  EXPECT_EQ(num(plc.comm(), "source"), 0);
  {
    const Fields r = plc.request(kLocate, 1);
    EXPECT_EQ(code(r), rc(cell::ResultCode::kCalibrationMissing)) << describe(r);
  }

  const CaptureRun run = captureFollowingPlan(plc, 20);
  ASSERT_EQ(run.recorded, 20) << describe(run.stopped) << daemon.log();
  EXPECT_EQ(num(plc.status(), "state"), 3) << "captures do not make the cell ready";
  ASSERT_EQ(code(plc.request(kSolve, 0)), 0);
  const Fields solved = plc.call("wait_solve 60", milliseconds(70000));
  ASSERT_EQ(num(solved, "solve_state"), 2) << describe(solved);
  std::cout << "20 planned captures: " << describe(solved) << "\n";
  EXPECT_EQ(num(solved, "verdict"), 0) << describe(solved);
  EXPECT_EQ(num(plc.status(), "state"), 3) << "a solve activates nothing";
  const Fields accept = plc.request(kAccept, 0);
  ASSERT_EQ(code(accept), 0) << describe(accept) << daemon.log();
  EXPECT_TRUE(plc.waitForState(1, milliseconds(5000))) << describe(plc.status()) << daemon.log();
  const Fields after = plc.status();
  EXPECT_EQ(num(after, "fault_code"), 0) << describe(after);
  EXPECT_EQ(num(plc.comm(), "source"), 2);
  for (std::uint16_t job : {1, 2}) {
    SCOPED_TRACE("pick after commissioning, job " + std::to_string(job));
    expectPickMatchesTruth(plc, config_file, job, 1.0, 0.1);
  }
  const calibration::CalibrationRecord record =
      calibration::readCalibrationFile(state / "calibration.yaml");
  const geometry::Transform truth = truthCamera(config_file);
  std::cout << "20-capture calibration vs truth: "
            << geometry::translationDistance(record.robot_T_camera, truth) << " mm, "
            << geometry::rotationAngleDeg(record.robot_T_camera, truth) << " deg\n";
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

}  // namespace
}  // namespace pickcell::integration
