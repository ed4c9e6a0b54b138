// Commissioning end to end on the simulated cell (commissioning_rig.hpp): captures, solves,
// accept, check_pose and teach_grasp through the register bank as a PLC sends them.
#include "commissioning_rig.hpp"

namespace pickcell::cell::commissioning_test {
namespace {

TEST_F(CommissioningTest, EveryPlannedPoseKeepsTheBoardInViewAndIsRecorded) {
  for (int i = 0; i < kCaptures; ++i) EXPECT_TRUE(wholeInView(boardPose(i), 25)) << "pose " << i;
  std::printf("[ measured ] capture_sample: %.1f ms each, worst view RMS %.3f px\n", capture_ms_,
              worst_view_rms_);
  EXPECT_EQ(recorded_, kCaptures);
  EXPECT_TRUE(worst_view_rms_ > 0 && worst_view_rms_ < 0.5) << worst_view_rms_;
  EXPECT_EQ(calibration::loadDataset(captures()).entries.size(), std::size_t{kCaptures});
  Rig rig(std::nullopt, captures());  // reopened, as after a restart: the set continues
  EXPECT_EQ(rig.block().sample_count, kCaptures);
}

TEST_F(CommissioningTest, CaptureRecordsTheBoardAndAnswersWithoutASetpoint) {
  Rig rig(offCalibration());
  Block b = rig.block();
  EXPECT_EQ(b.sample_count, 0);
  EXPECT_EQ(b.solve_state, 0);
  EXPECT_EQ(b.verdict, 0xFFFF);
  EXPECT_EQ(b.source, 1);           // the configuration's calibration
  EXPECT_EQ(b.next_index, 0xFFFF);  // no plan configured
  const Answer a = rig.send(Command::kCaptureSample, 0, capturePose(0));
  ASSERT_EQ(a.code, ResultCode::kSuccess) << a.detail;
  EXPECT_EQ(a.block[reg::kResultCommand - reg::kResultBase], 2);
  EXPECT_TRUE(a.setpointZero());
  EXPECT_TRUE(rig.rms(a) > 0 && rig.rms(a) < 0.5) << rig.rms(a);  // the view's PnP fit
  // The frame showed the board where the (noisy) robot put it.
  ASSERT_TRUE(rig.cell.last().base_T_flange.has_value());
  EXPECT_LT(translationDistance(*rig.cell.last().base_T_flange, capturePose(0)), 0.5);
  EXPECT_EQ(rig.block().sample_count, 1);
  EXPECT_TRUE(fs::is_regular_file(rig.store.captureDirectory() / "images/0001.png"));
  EXPECT_EQ(calibration::loadDataset(rig.store.captureDirectory()).entries.size(), 1u);
  // The next pick sees the work piece again and answers a setpoint.
  const Answer pick = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(pick.code, ResultCode::kSuccess) << pick.detail;
  EXPECT_FALSE(rig.cell.last().base_T_flange.has_value());
  EXPECT_FALSE(pick.setpointZero());
}

TEST_F(CommissioningTest, CaptureRefusesABadPoseADuplicateAndABoardOutOfView) {
  Rig rig(offCalibration());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Answer invalid = rig.sendValues(Command::kCaptureSample, 0, {400, 0, nan, 180, 0, 0});
  EXPECT_EQ(invalid.code, ResultCode::kInvalidRobotPose) << invalid.detail;
  EXPECT_EQ(rig.cell.grabs(), 0);
  ASSERT_EQ(rig.send(Command::kCaptureSample, 0, capturePose(4)).code, ResultCode::kSuccess);
  const Answer duplicate = rig.send(Command::kCaptureSample, 0, capturePose(4));
  EXPECT_EQ(duplicate.code, ResultCode::kDuplicatePose) << duplicate.detail;
  EXPECT_EQ(rig.cell.grabs(), 1);                                     // refused before the grab
  const Transform outside = inCamera(kBoard, 600, 0.42, 0, 5, 5, 0);  // half beyond the edge
  ASSERT_FALSE(wholeInView(outside, 0));
  const Answer cut = rig.send(Command::kCaptureSample, 0, flangeFor(outside));
  EXPECT_EQ(cut.code, ResultCode::kTargetNotFound) << cut.detail;
  EXPECT_TRUE(cut.setpointZero());
  // The state directory cannot take the image: storage_error.
  const fs::path images = rig.store.captureDirectory() / "images";
  fs::remove_all(images);
  std::ofstream(images) << "not a directory";
  const Answer storage = rig.send(Command::kCaptureSample, 0, capturePose(5));
  EXPECT_EQ(storage.code, ResultCode::kStorageError) << storage.detail;
  EXPECT_EQ(rig.warnings.size(), 1u);
  EXPECT_EQ(rig.block().sample_count, 1);
  EXPECT_EQ(calibration::loadDataset(rig.store.captureDirectory()).entries.size(), 1u);
}

TEST_F(CommissioningTest, WithoutACommissioningSectionOnlyAcceptRollbackAndTeachAreServed) {
  Rig rig(offCalibration(), {}, false);
  for (Command c :
       {Command::kCaptureSample, Command::kClearSamples, Command::kSolve, Command::kCheckPose}) {
    const Answer a = rig.send(c, 0, capturePose(0));
    EXPECT_EQ(a.code, ResultCode::kNotConfigured) << static_cast<int>(c) << ": " << a.detail;
  }
  EXPECT_EQ(rig.cell.grabs(), 0);
  EXPECT_FALSE(fs::exists(rig.store.captureDirectory()));
  EXPECT_EQ(rig.send(Command::kAccept).code, ResultCode::kNothingToAccept);
  EXPECT_EQ(rig.send(Command::kRollback).code, ResultCode::kNothingToAccept);
  EXPECT_EQ(rig.send(Command::kLocateAndPick, 3).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.send(Command::kTeachGrasp, 3, trueSetpoint()).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.store.readGrasps().size(), 1u);
}

TEST_F(CommissioningTest, SolveNeedsMinSamplesAndClearArchivesTheSet) {
  Rig rig(std::nullopt);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(rig.send(Command::kCaptureSample, 0, capturePose(i)).code, ResultCode::kSuccess);
  }
  const Answer few = rig.send(Command::kSolve);
  EXPECT_EQ(few.code, ResultCode::kTooFewSamples) << few.detail;
  EXPECT_NE(few.detail.find("min_samples is 15"), std::string::npos) << few.detail;
  EXPECT_EQ(rig.block().solve_state, 0);
  EXPECT_FALSE(rig.comm->solving());
  ASSERT_EQ(rig.send(Command::kClearSamples).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.block().sample_count, 0);
  std::vector<fs::path> archived;  // capture-<UTC time>
  for (const auto& e : fs::directory_iterator(rig.store.directory()))
    if (e.path().filename().string().rfind("capture-", 0) == 0) archived.push_back(e.path());
  ASSERT_EQ(archived.size(), 1u);
  EXPECT_EQ(calibration::loadDataset(archived[0]).entries.size(), 3u);
  rig.reopen();  // a restart with the new, empty set
  EXPECT_EQ(rig.block().sample_count, 0);
  // The same pose is no duplicate in the new set.
  EXPECT_EQ(rig.send(Command::kCaptureSample, 0, capturePose(0)).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.block().sample_count, 1);
}

// Picks continue during the solve; the commands that change the capture set or the calibration
// answer busy.
void expectBusyDuringTheSolve(Rig& rig) {
  for (Command c : {Command::kCaptureSample, Command::kClearSamples, Command::kSolve,
                    Command::kAccept, Command::kRollback}) {
    const Answer a = rig.send(c, 0, capturePose(30));
    EXPECT_EQ(a.code, ResultCode::kBusy) << static_cast<int>(c) << ": " << a.detail;
  }
  EXPECT_EQ(rig.block().solve_state, 1);
  const Answer pick = rig.send(Command::kLocateAndPick, 3);
  EXPECT_EQ(pick.code, ResultCode::kSuccess) << pick.detail;
  EXPECT_TRUE(rig.comm->solving()) << "the solve ended before the pick did: nothing overlapped";
}

// The commissioning block after the solve of the 20 good captures.
void expectOkSolve(const Block& b, const Rig& rig) {
  EXPECT_EQ(b.solve_state, 2);
  EXPECT_EQ(b.solve_count, 1);
  EXPECT_EQ(b.verdict, 0) << (rig.warnings.empty() ? "" : rig.warnings.back());
  EXPECT_EQ(b.used, 20);
  EXPECT_EQ(b.outliers, 0);
  EXPECT_TRUE(b.rms > 0 && b.rms < 0.1) << b.rms;
  EXPECT_TRUE(b.sigma_mm > 0 && b.sigma_mm < 0.3) << b.sigma_mm;
  EXPECT_TRUE(b.sigma_deg > 0 && b.sigma_deg < 0.03) << b.sigma_deg;
  // The rotation sigma adds over the working distance.
  EXPECT_TRUE(b.predicted_mm > b.sigma_mm && b.predicted_mm < 1.0) << b.predicted_mm;
}

TEST_F(CommissioningTest, ASolveOfGoodCapturesIsOkAndAcceptPutsItIntoService) {
  Rig rig(offCalibration(), captures());
  const Answer before = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(before.code, ResultCode::kSuccess) << before.detail;
  const double before_mm = translationDistance(rig.setpoint(before), trueSetpoint());

  const auto start = Clock::now();
  const Answer solve = rig.send(Command::kSolve);
  ASSERT_EQ(solve.code, ResultCode::kSuccess) << solve.detail;
  expectBusyDuringTheSolve(rig);
  const double seconds = rig.waitSolved(start);
  ASSERT_GT(seconds, 0) << "the solve did not end";
  const Block b = rig.block();
  std::printf(
      "[ measured ] solve of %d: %.2f s, RMS %.3f px, sigma %.4f mm %.5f deg, predicted "
      "%.4f mm\n",
      kCaptures, seconds, b.rms, b.sigma_mm, b.sigma_deg, b.predicted_mm);
  expectOkSolve(b, rig);
  EXPECT_EQ(b.source, 1);  // nothing activated yet
  EXPECT_FALSE(fs::exists(rig.store.activeFile()));

  const Answer accept = rig.send(Command::kAccept);
  ASSERT_EQ(accept.code, ResultCode::kSuccess) << accept.detail;
  EXPECT_TRUE(accept.setpointZero());
  EXPECT_EQ(rig.block().source, 2);
  EXPECT_FALSE(rig.store.hasPrevious());
  EXPECT_NEAR(rig.pick.config().calibration->sigma_mm, b.sigma_mm, 1e-6);  // float32 registers
  EXPECT_NEAR(rig.pick.config().calibration->sigma_deg, b.sigma_deg, 1e-7);
  const auto file = calibration::readCalibrationFile(rig.store.activeFile());
  const double cam_mm = translationDistance(file.robot_T_camera, kBaseTCamera);
  const double cam_deg = rotationAngleDeg(file.robot_T_camera, kBaseTCamera);
  const double board_mm = translationDistance(file.robot_T_target, kFlangeTTarget);
  ASSERT_TRUE(rig.pick.hasCalibration());
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(file.robot_T_camera, 1e-9));
  const Answer after = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(after.code, ResultCode::kSuccess) << after.detail;
  const double after_mm = translationDistance(rig.setpoint(after), trueSetpoint());
  std::printf(
      "[ measured ] base_T_camera error %.3f mm %.4f deg, flange_T_target %.3f mm; pick "
      "error %.2f mm before accept, %.3f mm after\n",
      cam_mm, cam_deg, board_mm, before_mm, after_mm);
  EXPECT_LT(cam_mm, 0.3);
  EXPECT_LT(cam_deg, 0.04);
  EXPECT_LT(board_mm, 0.3);
  EXPECT_GT(before_mm, 3.0);
  EXPECT_LT(after_mm, 0.5);
  EXPECT_GT(translationDistance(rig.setpoint(before), rig.setpoint(after)), 2.0);
  EXPECT_EQ(rig.send(Command::kAccept).code, ResultCode::kNothingToAccept);
}

TEST_F(CommissioningTest, CheckPoseAndTeachGraspUseTheAcceptedCalibration) {
  Rig rig(std::nullopt, captures());
  EXPECT_EQ(rig.block().source, 0);
  EXPECT_FALSE(rig.comm->hasCalibration());
  EXPECT_EQ(rig.send(Command::kLocateAndPick, 3).code, ResultCode::kCalibrationMissing);
  EXPECT_EQ(rig.send(Command::kCheckPose, 0, capturePose(3)).code, ResultCode::kCalibrationMissing);
  EXPECT_EQ(rig.send(Command::kTeachGrasp, 3, trueSetpoint()).code,
            ResultCode::kCalibrationMissing);
  rig.solveAndAccept();
  EXPECT_TRUE(rig.comm->hasCalibration());
  const Answer check = rig.send(Command::kCheckPose, 0, capturePose(3));
  ASSERT_EQ(check.code, ResultCode::kSuccess) << check.detail;
  EXPECT_TRUE(check.setpointZero());
  const Block good = rig.block();
  // The robot says 10 mm along base x from where its flange really is.
  rig.cell.holdFlangeAt(capturePose(3));
  const Transform wrong =
      makeTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(10, 0, 0)) * capturePose(3);
  ASSERT_EQ(rig.send(Command::kCheckPose, 0, wrong).code, ResultCode::kSuccess);
  const Block drift = rig.block();
  rig.cell.holdFlangeAt(std::nullopt);
  std::printf(
      "[ measured ] check_pose: %.3f mm %.4f deg at a capture pose, %.3f mm with robot_* "
      "10 mm off\n",
      good.check_mm, good.check_deg, drift.check_mm);
  EXPECT_LT(good.check_mm, 0.5);  // drift_warning_mm
  EXPECT_LT(good.check_deg, 0.05);
  EXPECT_EQ(good.drift, 0);
  EXPECT_NEAR(drift.check_mm, 10.0, 0.5);
  EXPECT_EQ(drift.drift, 1);
  ASSERT_FALSE(rig.warnings.empty());
  EXPECT_NE(rig.warnings.back().find("drift warning"), std::string::npos) << rig.warnings.back();
  ASSERT_EQ(rig.send(Command::kCheckPose, 0, capturePose(7)).code, ResultCode::kSuccess);
  EXPECT_EQ(rig.block().drift, 0);

  // Jogged to a grasp 5 mm further and turned 10 deg from the configured one.
  const Transform taught =
      trueSetpoint() * makeTransform(geometry::rotZ(degToRad(10)), Eigen::Vector3d(0, 0, 5));
  const Answer teach = rig.send(Command::kTeachGrasp, 3, taught);
  ASSERT_EQ(teach.code, ResultCode::kSuccess) << teach.detail;
  EXPECT_TRUE(teach.setpointZero());
  const auto grasps = rig.store.readGrasps();
  ASSERT_EQ(grasps.count(3), 1u);
  EXPECT_TRUE(rig.pick.findJob(3)->work_T_flange.isApprox(grasps.at(3), 1e-9));
  EXPECT_GT(translationDistance(grasps.at(3), trueGrasp()), 4.0);
  const Answer pick = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(pick.code, ResultCode::kSuccess) << pick.detail;
  std::printf("[ measured ] pick after teach_grasp: %.3f mm %.4f deg from the taught pose\n",
              translationDistance(rig.setpoint(pick), taught),
              rotationAngleDeg(rig.setpoint(pick), taught));
  EXPECT_LT(translationDistance(rig.setpoint(pick), taught), 0.1);
  EXPECT_LT(rotationAngleDeg(rig.setpoint(pick), taught), 0.03);
  EXPECT_EQ(rig.send(Command::kTeachGrasp, 9, taught).code, ResultCode::kUnknownJob);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(rig.sendValues(Command::kTeachGrasp, 3, {nan, 0, 0, 0, 0, 0}).code,
            ResultCode::kInvalidRobotPose);
  EXPECT_EQ(rig.store.readGrasps().size(), 1u);
}

TEST_F(CommissioningTest, ANotOkVerdictNeedsAcceptOverrideAndRollbackRestoresThePrevious) {
  Rig rig(std::nullopt, captures());
  const calibration::CalibrationRecord first = rig.solveAndAccept();
  const std::string first_bytes = text(rig.store.activeFile());
  ASSERT_EQ(rig.send(Command::kClearSamples).code, ResultCode::kSuccess);
  for (int i = 0; i < 18; ++i) {  // tilts and turns a sixth of the good set's
    ASSERT_EQ(rig.send(Command::kCaptureSample, 0, capturePose(i, 0.15)).code, ResultCode::kSuccess)
        << i;
  }
  const auto start = Clock::now();
  ASSERT_EQ(rig.send(Command::kSolve).code, ResultCode::kSuccess);
  ASSERT_GT(rig.waitSolved(start), 0);
  EXPECT_EQ(rig.block().solve_count, 2);
  EXPECT_EQ(rig.block().verdict, 2) << (rig.warnings.empty() ? "" : rig.warnings.back());
  EXPECT_EQ(rig.send(Command::kAccept).code, ResultCode::kVerdictNotOk);
  // accept never overrides, whatever job holds: a PLC that picked job 1 last and then writes only
  // command and request_id must not put a calibration into service that is not ok.
  for (std::uint16_t job : {1, 2, 65535}) {
    EXPECT_EQ(rig.send(Command::kAccept, job).code, ResultCode::kVerdictNotOk) << "job " << job;
  }
  EXPECT_EQ(text(rig.store.activeFile()), first_bytes);
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(first.robot_T_camera, 1e-9));

  const Answer overridden = rig.send(Command::kAcceptOverride);
  ASSERT_EQ(overridden.code, ResultCode::kSuccess) << overridden.detail;
  EXPECT_EQ(overridden.block[reg::kResultCommand - reg::kResultBase], 9);
  const auto second = calibration::readCalibrationFile(rig.store.activeFile());
  const std::string second_bytes = text(rig.store.activeFile());
  EXPECT_NE(second_bytes, first_bytes);
  EXPECT_EQ(text(rig.store.previousFile()), first_bytes);
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(second.robot_T_camera, 1e-9));

  ASSERT_EQ(rig.send(Command::kRollback).code, ResultCode::kSuccess);
  EXPECT_EQ(text(rig.store.activeFile()), first_bytes);
  EXPECT_EQ(text(rig.store.previousFile()), second_bytes);
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(first.robot_T_camera, 1e-9));
  EXPECT_EQ(rig.block().source, 2);
  const Answer pick = rig.send(Command::kLocateAndPick, 3);
  ASSERT_EQ(pick.code, ResultCode::kSuccess) << pick.detail;
  EXPECT_LT(translationDistance(rig.setpoint(pick), trueSetpoint()), 1.0);
  ASSERT_EQ(rig.send(Command::kRollback).code, ResultCode::kSuccess);
  EXPECT_EQ(text(rig.store.activeFile()), second_bytes);
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(second.robot_T_camera, 1e-9));
}

}  // namespace
}  // namespace pickcell::cell::commissioning_test
