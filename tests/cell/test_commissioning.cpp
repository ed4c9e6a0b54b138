// Commissioning end to end: a real PickCycle and RegisterBank, and a simulated robot cell that
// renders the board on the flange where robot_* puts it (with robot noise), the work piece
// otherwise. Requests go through the bank as a PLC writes them; answers are read back from it.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "cell/commissioning.hpp"
#include "cell/word_codec.hpp"
#include "sim/sim_scene.hpp"
#include "support/cell_scene.hpp"
#include "support/temp_dir.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::cell {
namespace {

namespace fs = std::filesystem;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::rotationAngleDeg;
using geometry::Transform;
using geometry::translationDistance;
using pickcell::testing::TempDir;
using Clock = std::chrono::steady_clock;

// The cell: a 640 x 480 camera 800 mm above the table looking down; the lens is known
// (calibrated: true), so the solve keeps it fixed.
const vision::CameraIntrinsics kLens = pickcell::testing::makeCamera(
    640, 480, 800.0, 800.0, 321.0, 238.5, {-0.15, 0.05, 0.0, 0.0, 0.0}, true);
const vision::TargetSpec kBoard =
    pickcell::testing::makeGrid(vision::TargetType::kCirclesAsymmetric, 11, 4, 15.0, 9.0);
const vision::TargetSpec kPart = pickcell::testing::asymmetricGrid();
const Transform kBaseTCamera = geometry::fromXyzMmRpyDeg({450, 20, 820, 178, 1.5, 91});
const Transform kFlangeTTarget = geometry::fromXyzMmRpyDeg({-50, -75, 20, 180, 0, 0});

// A target's pose in the camera: its centre at `depth` on the ray (ox, oy, 1), tilted about the
// camera's x and y axes and turned about its normal (deg).
Transform inCamera(const vision::TargetSpec& t, double depth, double ox, double oy, double tx,
                   double ty, double turn) {
  const geometry::Matrix3 r =
      geometry::rotX(degToRad(tx)) * geometry::rotY(degToRad(ty)) * geometry::rotZ(degToRad(turn));
  return makeTransform(
      r, Eigen::Vector3d(ox * depth, oy * depth, depth) - r * celltest::boardCentre(t));
}

// Capture pose i of the board: depth 540..680 mm, tilts up to 25 deg and turns up to 35 deg,
// times `rotation`.
Transform boardPose(int i, double rotation = 1.0) {
  const double depth = 540 + 140 * std::fmod(0.618034 * i, 1.0);
  return inCamera(kBoard, depth, 0.07 * std::sin(2.3 * i), 0.05 * std::cos(1.9 * i),
                  rotation * 25 * std::sin(1.7 * i + 0.3), rotation * 25 * std::cos(1.1 * i),
                  rotation * 35 * std::sin(0.9 * i + 1));
}
Transform flangeFor(const Transform& camera_T_target) {
  return kBaseTCamera * camera_T_target * kFlangeTTarget.inverse();
}
Transform capturePose(int i, double rotation = 1.0) {
  return flangeFor(boardPose(i, rotation));
}

bool wholeInView(const Transform& camera_T_target, double margin_px) {
  for (const auto& p : vision::objectPoints(kBoard)) {
    const Eigen::Vector2d px = vision::project(kLens, camera_T_target * p);
    if (px.x() < margin_px || px.y() < margin_px || px.x() > 640 - margin_px ||
        px.y() > 480 - margin_px) {
      return false;
    }
  }
  return true;
}

Transform workPose() {
  return inCamera(kPart, 700, 0.04, -0.03, 10, -8, 15);
}
// The true pick: flange 60 mm in front of the part's centre, its z axis 8 deg off straight down.
Transform trueSetpoint() {
  const Transform base_T_work = kBaseTCamera * workPose();
  const Eigen::Vector3d origin =
      base_T_work * (celltest::boardCentre(kPart) + Eigen::Vector3d(0, 0, -60));
  return makeTransform(geometry::rotX(degToRad(188)) * geometry::rotZ(degToRad(30)), origin);
}
Transform trueGrasp() {
  return (kBaseTCamera * workPose()).inverse() * trueSetpoint();
}

// The robot's recorded poses are off by 0.05 mm / 0.01 deg (1 sigma), as the shipped sim cell's.
sim::SimSceneConfig sceneConfig() {
  sim::SimSceneConfig c;
  c.intrinsics = kLens;
  c.target = kPart;
  c.camera_T_targets = {workPose()};
  c.base_T_camera = kBaseTCamera;
  c.flange_target = sim::SimFlangeTarget{kBoard, kFlangeTTarget, {0.05, 0.01}, {}, 9};
  return c;
}

/// The camera of the simulated cell: the board where the robot put the flange (robot_*, or
/// where holdFlangeAt says the robot really is), the work piece when no flange pose is set.
class SimCell : public FrameSource {
 public:
  SimCell() : scene_(sceneConfig()) {}
  Frame grab(std::chrono::milliseconds /*timeout*/) override {
    ++grabs_;
    const std::optional<Transform> flange = flange_ && true_flange_ ? true_flange_ : flange_;
    last_ = flange ? scene_.nextFlange(*flange) : scene_.next();
    return celltest::okFrame(last_.image);
  }
  int width() const override { return 640; }
  int height() const override { return 480; }
  void setFlangePose(const std::optional<Transform>& base_T_flange) override {
    flange_ = base_T_flange;
  }
  void holdFlangeAt(std::optional<Transform> base_T_flange) { true_flange_ = base_T_flange; }
  int grabs() const { return grabs_; }
  const sim::SimFrame& last() const { return last_; }

 private:
  sim::SimScene scene_;
  std::optional<Transform> flange_;
  std::optional<Transform> true_flange_;
  sim::SimFrame last_;
  int grabs_ = 0;
};

// A configured calibration 3.7 mm and 0.2 deg off the truth.
CellCalibration offCalibration() {
  const Transform error = makeTransform(geometry::rotY(degToRad(0.2)), {3, -2, 1});
  CellCalibration calibration;
  calibration.camera = kLens;
  calibration.base_T_camera = kBaseTCamera * error;
  calibration.file = "configured.yaml";
  return calibration;
}

PickCycleConfig cycleConfig(std::optional<CellCalibration> calibration) {
  PickCycleConfig c;
  c.jobs = {Job{3, "part", kPart, trueGrasp()}};
  c.calibration = std::move(calibration);
  c.grab_timeout = std::chrono::milliseconds(500);
  return c;
}

CommissioningConfig commissioning() {
  CommissioningConfig c;  // min_samples 15, drift_warning 0.5 mm / 0.1 deg
  c.target = kBoard;
  c.camera = kLens;
  return c;
}

struct Answer {
  ResultCode code = ResultCode::kPending;
  std::vector<std::uint16_t> block;  ///< result registers 100..118
  std::string detail;
  bool setpointZero() const {  // setpoint_* are registers 104..115
    return std::all_of(block.begin() + 4, block.begin() + 16, [](auto w) { return w == 0; });
  }
};

/// The commissioning block, decoded.
struct Block {
  int sample_count = 0, solve_state = 0, solve_count = 0, verdict = 0, outliers = 0, used = 0;
  int source = 0, drift = 0, next_index = 0;
  double rms = 0, sigma_mm = 0, sigma_deg = 0, predicted_mm = 0, check_mm = 0, check_deg = 0;
};

// A float32 register pair (ABCD) of a register image.
double real(const std::vector<std::uint16_t>& w, std::size_t at) {
  return decodeReal({w[at], w[at + 1]}, ValueEncoding::kFloat32, WordOrder::kAbcd, 0);
}

std::string text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

struct Rig {
  explicit Rig(std::optional<CellCalibration> calibration, const fs::path& captures = {},
               bool with_config = true)
      : store(dir / "state"), pick(cycleConfig(calibration), cell) {
    if (!captures.empty()) {
      fs::create_directories(store.directory());
      fs::copy(captures, store.captureDirectory(), fs::copy_options::recursive);
    }
    source = calibration ? CalibrationSource::kConfiguration : CalibrationSource::kNone;
    if (with_config) config = commissioning();
    reopen();
  }
  // A new Commissioning over the same state directory, as after a restart.
  void reopen() {
    comm.reset();
    CommissioningHooks hooks;
    hooks.warning = [this](const std::string& w) { warnings.push_back(w); };
    comm = std::make_unique<Commissioning>(config, store, pick, cell, bank, source, hooks);
  }

  Answer send(Command command, std::uint16_t job = 0,
              const Transform& robot = Transform::Identity()) {
    const auto v = geometry::toValues(geometry::PoseConvention::kXyzMmRpyDeg, robot);
    return sendValues(command, job, {v[0], v[1], v[2], v[3], v[4], v[5]});
  }

  Answer sendValues(Command command, std::uint16_t job, const std::array<double, 6>& values) {
    std::vector<std::uint16_t> words{static_cast<std::uint16_t>(command), job};
    for (double v : values) {
      const Words w = encodeReal(v, ValueEncoding::kFloat32, WordOrder::kAbcd, 0.001).words;
      words.insert(words.end(), w.begin(), w.end());
    }
    EXPECT_EQ(bank.plcWrite(reg::kCommand, words), ModbusException::kNone);
    const std::array<std::uint16_t, 1> id{next_id++};
    bank.plcWrite(reg::kRequestId, id);
    const PlcRequest request = bank.readRequest();
    EXPECT_TRUE(bank.beginRequest(request));
    const CycleOutcome out = comm->run(request);
    EXPECT_EQ(bank.publishResult(out.result), PublishOutcome::kPublished);
    Answer a;
    a.block.resize(reg::kResultEnd - reg::kResultBase);
    bank.plcRead(reg::kResultBase, static_cast<std::uint16_t>(a.block.size()), a.block);
    EXPECT_EQ(a.block[0], id[0]);
    a.code = static_cast<ResultCode>(a.block[reg::kResultCode - reg::kResultBase]);
    a.detail = out.detail;
    return a;
  }

  Transform setpoint(const Answer& a) { return celltest::Plc(bank).setpoint(a.block); }
  double rms(const Answer& a) const {
    return real(a.block, reg::kReprojectionRms - reg::kResultBase);
  }

  Block block() const {
    const std::vector<std::uint16_t> w = bank.snapshot();
    Block b{w[reg::kSampleCount],       w[reg::kSolveState],    w[reg::kSolveCount],
            w[reg::kCalibVerdict],      w[reg::kCalibOutliers], w[reg::kCalibSamplesUsed],
            w[reg::kCalibrationSource], w[reg::kDriftWarning],  w[reg::kNextPoseIndex]};
    b.rms = real(w, reg::kCalibRms);
    b.sigma_mm = real(w, reg::kCalibSigmaMm);
    b.sigma_deg = real(w, reg::kCalibSigmaDeg);
    b.predicted_mm = real(w, reg::kCalibPredictedError);
    b.check_mm = real(w, reg::kCheckErrorMm);
    b.check_deg = real(w, reg::kCheckErrorDeg);
    return b;
  }

  // Waits for the background solve; returns its wall-clock seconds (< 0: it did not end).
  double waitSolved(Clock::time_point since) const {
    while (comm->solving()) {
      if (Clock::now() - since > std::chrono::seconds(60)) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::chrono::duration<double>(Clock::now() - since).count();
  }

  // solve, wait, accept: the accepted file's record.
  calibration::CalibrationRecord solveAndAccept(std::uint16_t job = 0) {
    const auto start = Clock::now();
    EXPECT_EQ(send(Command::kSolve).code, ResultCode::kSuccess);
    EXPECT_GT(waitSolved(start), 0);
    const Answer a = send(Command::kAccept, job);
    EXPECT_EQ(a.code, ResultCode::kSuccess) << a.detail;
    return calibration::readCalibrationFile(store.activeFile());
  }

  TempDir dir;
  RegisterBank bank;
  StateStore store;
  SimCell cell;
  PickCycle pick;
  std::vector<std::string> warnings;
  std::optional<CommissioningConfig> config;
  CalibrationSource source = CalibrationSource::kNone;
  std::unique_ptr<Commissioning> comm;
  std::uint16_t next_id = 1;
};

// 20 captures at the planned poses, made once (through Commissioning) and copied into each test
// that needs a full capture set.
class CommissioningTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    captures_ = new TempDir("pickcell-captures");
    recorded_ = 0;  // also when the suite is repeated
    worst_view_rms_ = 0;
    Rig rig(std::nullopt);
    const auto start = Clock::now();
    for (int i = 0; i < kCaptures; ++i) {
      const Answer a = rig.send(Command::kCaptureSample, 0, capturePose(i));
      if (a.code == ResultCode::kSuccess) ++recorded_;
      worst_view_rms_ = std::max(worst_view_rms_, rig.rms(a));
    }
    capture_ms_ =
        std::chrono::duration<double, std::milli>(Clock::now() - start).count() / kCaptures;
    fs::copy(rig.store.captureDirectory(), captures_->path() / "capture",
             fs::copy_options::recursive);
  }
  static void TearDownTestSuite() {
    delete captures_;
    captures_ = nullptr;
  }
  static fs::path captures() { return captures_->path() / "capture"; }

  static constexpr int kCaptures = 20;
  static inline TempDir* captures_ = nullptr;
  static inline int recorded_ = 0;
  static inline double worst_view_rms_ = 0;
  static inline double capture_ms_ = 0;
};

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

TEST_F(CommissioningTest, ANotOkVerdictNeedsTheOverrideAndRollbackRestoresThePrevious) {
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
  EXPECT_EQ(text(rig.store.activeFile()), first_bytes);
  EXPECT_TRUE(rig.pick.config().calibration->base_T_camera.isApprox(first.robot_T_camera, 1e-9));

  ASSERT_EQ(rig.send(Command::kAccept, 1).code, ResultCode::kSuccess);  // the override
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
}  // namespace pickcell::cell
