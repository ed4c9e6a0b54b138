// What register map version 3 changed in commissioning, on the simulated cell
// (commissioning_rig.hpp): accept_override is the only override, rollback returns to the
// configuration's calibration, a solve without a solution has nothing to accept, a running solve
// and a failed check_pose leave nothing stale in the registers, and the sigma in service has one
// meaning.
#include "commissioning_rig.hpp"

namespace pickcell::cell::commissioning_test {
namespace {

// The configuration's calibration as a real file: offCalibration's camera pose, with the board.
CellCalibration configuredFile(const fs::path& file) {
  calibration::CalibrationRecord r;
  r.mount = calibration::Mount::kEyeToHand;
  r.robot_T_camera = offCalibration().base_T_camera;
  r.robot_T_target = kFlangeTTarget;
  r.camera = kLens;
  calibration::writeCalibrationFile(file, r);
  return cellCalibration(calibration::readCalibrationFile(file), file.string());
}

bool isBaseTCamera(const Rig& rig, const Transform& base_T_camera) {
  return rig.pick.config().calibration->base_T_camera.isApprox(base_T_camera, 1e-9);
}

TEST_F(CommissioningTest, RollbackAfterTheFirstAcceptReturnsToTheConfigurationsCalibration) {
  TempDir etc;
  const fs::path configured_file = etc / "calibration.yaml";
  const CellCalibration configured = configuredFile(configured_file);
  Rig rig(configured, captures());
  ASSERT_EQ(rig.block().source, 1);
  EXPECT_EQ(rig.send(Command::kRollback).code, ResultCode::kNothingToAccept);  // nothing accepted

  const calibration::CalibrationRecord accepted = rig.solveAndAccept();
  EXPECT_EQ(rig.block().source, 2);
  ASSERT_TRUE(rig.store.hasPrevious()) << "the configuration's calibration was not kept";
  EXPECT_EQ(StateStore::keptConfiguration(rig.store.previousFile()), configured_file);
  EXPECT_NE(text(rig.store.previousFile()).find(text(configured_file)), std::string::npos);

  const Answer back = rig.send(Command::kRollback);
  ASSERT_EQ(back.code, ResultCode::kSuccess) << back.detail;
  EXPECT_EQ(rig.block().source, 1);
  EXPECT_TRUE(isBaseTCamera(rig, configured.base_T_camera));
  EXPECT_EQ(rig.pick.config().calibration->file, configured_file.string());
  // A restart serves the configuration's file again (the daemon takes it when readActive has
  // none), and the accepted calibration waits as the previous one.
  EXPECT_FALSE(rig.store.readActive().has_value());
  EXPECT_FALSE(StateStore::keptConfiguration(rig.store.previousFile()).has_value());
  const Answer pick = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(pick.code, ResultCode::kSuccess) << pick.detail;
  EXPECT_GT(translationDistance(rig.setpoint(pick), trueSetpoint()), 3.0) << "not the configured";

  ASSERT_EQ(rig.send(Command::kRollback).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.block().source, 2);
  EXPECT_TRUE(isBaseTCamera(rig, accepted.robot_T_camera));
  EXPECT_EQ(StateStore::keptConfiguration(rig.store.previousFile()), configured_file);
  EXPECT_TRUE(rig.warnings.empty()) << rig.warnings.front();
}

TEST_F(CommissioningTest, RollbackWithNothingActiveBeforeTheAcceptSaysSo) {
  Rig rig(std::nullopt, captures());
  // A previous file left from before (the active one was removed by hand) was not in service.
  fs::create_directories(rig.store.directory());
  calibration::writeCalibrationFile(rig.store.previousFile(), calibration::CalibrationRecord{});
  rig.solveAndAccept();
  EXPECT_FALSE(rig.store.hasPrevious());
  const Answer a = rig.send(Command::kRollback);
  EXPECT_EQ(a.code, ResultCode::kNothingToAccept);
  EXPECT_NE(a.detail.find("no calibration was active before the last accept"), std::string::npos)
      << a.detail;
  EXPECT_NE(resultCodeDescription(ResultCode::kNothingToAccept)
                .find("rollback: no calibration was active before the last accept"),
            std::string::npos);
  EXPECT_EQ(rig.block().source, 2);
}

TEST_F(CommissioningTest, ASolveWithoutASolutionHasNothingToAcceptNotEvenWithTheOverride) {
  Rig rig(std::nullopt);
  for (int i = 0; i < 15; ++i) {  // the board never turns: no rotation to solve from
    ASSERT_EQ(rig.send(Command::kCaptureSample, 0, capturePose(i, 0.0)).code,
              ResultCode::kSuccess)
        << i;
  }
  const Block b = rig.solveAndWait();
  std::printf("[ measured ] solve of 15 unturned views: verdict %d, %d samples used\n", b.verdict,
              b.used);
  ASSERT_NE(b.verdict, 0);
  ASSERT_EQ(b.used, 0) << "the solve found a solution; this test needs one without";
  for (Command c : {Command::kAccept, Command::kAcceptOverride}) {
    const Answer a = rig.send(c);
    EXPECT_EQ(a.code, ResultCode::kNothingToAccept) << static_cast<int>(c) << ": " << a.detail;
    EXPECT_NE(a.detail.find("no solution"), std::string::npos) << a.detail;
  }
  EXPECT_FALSE(fs::exists(rig.store.activeFile()));
  EXPECT_FALSE(rig.pick.hasCalibration());
  EXPECT_NE(resultCodeDescription(ResultCode::kNothingToAccept)
                .find("or the last solve found no solution"),
            std::string::npos);
}

// A running solve shows none in calib_*; after a rollback the sigma in service is the largest
// per-axis one, as calib_sigma_* give it, or not known: never the file's sqrt(trace).
TEST_F(CommissioningTest, ARunningSolveShowsNoneAndTheSigmaInServiceHasOneMeaning) {
  Rig rig(std::nullopt, captures());
  const calibration::CalibrationRecord first = rig.solveAndAccept();
  const Block solved = rig.block();
  EXPECT_NEAR(rig.pick.config().calibration->sigma_mm, solved.sigma_mm, 1e-6);
  ASSERT_GT(first.camera_sigma_mm, solved.sigma_mm * 1.2) << "the file's sigma is sqrt(trace)";

  ASSERT_EQ(rig.send(Command::kSolve).code, ResultCode::kSuccess);
  const Block running = rig.block();
  ASSERT_TRUE(rig.comm->solving()) << "the solve ended before the block was read";
  EXPECT_EQ(running.solve_state, 1);
  EXPECT_EQ(running.solve_count, 1);
  EXPECT_EQ(running.verdict, 0xFFFF);
  EXPECT_EQ(running.used, 0);
  EXPECT_EQ(running.outliers, 0);
  EXPECT_EQ(running.rms, 0.0);
  EXPECT_EQ(running.sigma_mm, 0.0);
  EXPECT_EQ(running.sigma_deg, 0.0);
  EXPECT_EQ(running.predicted_mm, 0.0);
  ASSERT_GT(rig.waitSolved(Clock::now()), 0);
  const Block again = rig.block();
  EXPECT_EQ(again.solve_count, 2);
  EXPECT_EQ(again.verdict, 0);
  EXPECT_EQ(again.used, 20);

  ASSERT_EQ(rig.send(Command::kAccept).code, ResultCode::kSuccess);
  ASSERT_EQ(rig.send(Command::kRollback).code, ResultCode::kSuccess);  // to `first`, from its file
  const CellCalibration& rolled_back = *rig.pick.config().calibration;
  EXPECT_TRUE(rolled_back.sigma_mm == 0.0 ||
              std::abs(rolled_back.sigma_mm - solved.sigma_mm) < 1e-6)
      << rolled_back.sigma_mm << " mm is neither the per-axis " << solved.sigma_mm
      << " mm nor unknown (0)";
  EXPECT_TRUE(rolled_back.sigma_deg == 0.0 ||
              std::abs(rolled_back.sigma_deg - solved.sigma_deg) < 1e-7)
      << rolled_back.sigma_deg;
  const CellCalibration restarted = cellCalibration(*rig.store.readActive(), "restart");
  EXPECT_EQ(restarted.sigma_mm, rolled_back.sigma_mm);
}

TEST_F(CommissioningTest, AFailedCheckPoseLeavesNoCheckToRead) {
  Rig rig(std::nullopt, captures());
  EXPECT_EQ(rig.block().check_mm, kNoCheckValue);  // none since start
  EXPECT_EQ(rig.block().check_deg, kNoCheckValue);
  rig.solveAndAccept();
  // A drifted check first: 10 mm off, drift_warning 1.
  rig.cell.holdFlangeAt(capturePose(3));
  const Transform wrong =
      makeTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(10, 0, 0)) * capturePose(3);
  ASSERT_EQ(rig.send(Command::kCheckPose, 0, wrong).code, ResultCode::kSuccess);
  rig.cell.holdFlangeAt(std::nullopt);
  ASSERT_NEAR(rig.block().check_mm, 10.0, 0.5);
  ASSERT_EQ(rig.block().drift, 1);

  const Transform outside = flangeFor(inCamera(kBoard, 600, 0.42, 0, 5, 5, 0));
  const Answer lost = rig.send(Command::kCheckPose, 0, outside);
  ASSERT_EQ(lost.code, ResultCode::kTargetNotFound) << lost.detail;
  Block b = rig.block();
  EXPECT_EQ(b.check_mm, kNoCheckValue) << "the last good check is still shown";
  EXPECT_EQ(b.check_deg, kNoCheckValue);
  EXPECT_EQ(b.drift, 0);

  ASSERT_EQ(rig.send(Command::kCheckPose, 0, capturePose(7)).code, ResultCode::kSuccess);
  EXPECT_LT(rig.block().check_mm, 0.5);
  EXPECT_GE(rig.block().check_mm, 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Answer invalid = rig.sendValues(Command::kCheckPose, 0, {nan, 0, 0, 0, 0, 0});
  ASSERT_EQ(invalid.code, ResultCode::kInvalidRobotPose);
  b = rig.block();
  EXPECT_EQ(b.check_mm, kNoCheckValue);
  EXPECT_EQ(b.check_deg, kNoCheckValue);
  EXPECT_EQ(b.drift, 0);
}

}  // namespace
}  // namespace pickcell::cell::commissioning_test
