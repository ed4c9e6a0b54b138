// The commissioning tests' cell: a real PickCycle and RegisterBank, and a simulated robot cell
// that renders the board on the flange where robot_* puts it (with robot noise), the work piece
// otherwise. Requests go through the bank as a PLC writes them; answers are read back from it.
// Shared by test_commissioning*.cpp; the CommissioningTest suite records its captures once.
#pragma once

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

namespace pickcell::cell::commissioning_test {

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
inline const vision::CameraIntrinsics kLens = pickcell::testing::makeCamera(
    640, 480, 800.0, 800.0, 321.0, 238.5, {-0.15, 0.05, 0.0, 0.0, 0.0}, true);
inline const vision::TargetSpec kBoard =
    pickcell::testing::makeGrid(vision::TargetType::kCirclesAsymmetric, 11, 4, 15.0, 9.0);
inline const vision::TargetSpec kPart = pickcell::testing::asymmetricGrid();
inline const Transform kBaseTCamera = geometry::fromXyzMmRpyDeg({450, 20, 820, 178, 1.5, 91});
inline const Transform kFlangeTTarget = geometry::fromXyzMmRpyDeg({-50, -75, 20, 180, 0, 0});

// A target's pose in the camera: its centre at `depth` on the ray (ox, oy, 1), tilted about the
// camera's x and y axes and turned about its normal (deg).
inline Transform inCamera(const vision::TargetSpec& t, double depth, double ox, double oy,
                          double tx, double ty, double turn) {
  const geometry::Matrix3 r =
      geometry::rotX(degToRad(tx)) * geometry::rotY(degToRad(ty)) * geometry::rotZ(degToRad(turn));
  return makeTransform(
      r, Eigen::Vector3d(ox * depth, oy * depth, depth) - r * celltest::boardCentre(t));
}

// Capture pose i of the board: depth 540..680 mm, tilts up to 25 deg and turns up to 35 deg,
// times `rotation`.
inline Transform boardPose(int i, double rotation = 1.0) {
  const double depth = 540 + 140 * std::fmod(0.618034 * i, 1.0);
  return inCamera(kBoard, depth, 0.07 * std::sin(2.3 * i), 0.05 * std::cos(1.9 * i),
                  rotation * 25 * std::sin(1.7 * i + 0.3), rotation * 25 * std::cos(1.1 * i),
                  rotation * 35 * std::sin(0.9 * i + 1));
}
inline Transform flangeFor(const Transform& camera_T_target) {
  return kBaseTCamera * camera_T_target * kFlangeTTarget.inverse();
}
inline Transform capturePose(int i, double rotation = 1.0) {
  return flangeFor(boardPose(i, rotation));
}

inline bool wholeInView(const Transform& camera_T_target, double margin_px) {
  for (const auto& p : vision::objectPoints(kBoard)) {
    const Eigen::Vector2d px = vision::project(kLens, camera_T_target * p);
    if (px.x() < margin_px || px.y() < margin_px || px.x() > 640 - margin_px ||
        px.y() > 480 - margin_px) {
      return false;
    }
  }
  return true;
}

inline Transform workPose() {
  return inCamera(kPart, 700, 0.04, -0.03, 10, -8, 15);
}
// The true pick: flange 60 mm in front of the part's centre, its z axis 8 deg off straight down.
inline Transform trueSetpoint() {
  const Transform base_T_work = kBaseTCamera * workPose();
  const Eigen::Vector3d origin =
      base_T_work * (celltest::boardCentre(kPart) + Eigen::Vector3d(0, 0, -60));
  return makeTransform(geometry::rotX(degToRad(188)) * geometry::rotZ(degToRad(30)), origin);
}
inline Transform trueGrasp() {
  return (kBaseTCamera * workPose()).inverse() * trueSetpoint();
}

// The robot's recorded poses are off by 0.05 mm / 0.01 deg (1 sigma), as the shipped sim cell's.
inline sim::SimSceneConfig sceneConfig() {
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
inline CellCalibration offCalibration() {
  const Transform error = makeTransform(geometry::rotY(degToRad(0.2)), {3, -2, 1});
  CellCalibration calibration;
  calibration.camera = kLens;
  calibration.base_T_camera = kBaseTCamera * error;
  calibration.file = "configured.yaml";
  return calibration;
}

inline PickCycleConfig cycleConfig(std::optional<CellCalibration> calibration) {
  PickCycleConfig c;
  c.jobs = {Job{3, "part", kPart, trueGrasp()}};
  c.calibration = std::move(calibration);
  c.grab_timeout = std::chrono::milliseconds(500);
  return c;
}

inline CommissioningConfig commissioning() {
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
inline double real(const std::vector<std::uint16_t>& w, std::size_t at) {
  return decodeReal({w[at], w[at + 1]}, ValueEncoding::kFloat32, WordOrder::kAbcd, 0);
}

inline std::string text(const fs::path& path) {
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

  // solve and wait: the commissioning block once it ended.
  Block solveAndWait() {
    const auto start = Clock::now();
    const Answer a = send(Command::kSolve);
    EXPECT_EQ(a.code, ResultCode::kSuccess) << a.detail;
    EXPECT_GT(waitSolved(start), 0);
    return block();
  }

  // solve, wait, accept (or accept_override): the accepted file's record.
  calibration::CalibrationRecord solveAndAccept(Command accept = Command::kAccept) {
    solveAndWait();
    const Answer a = send(accept);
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

}  // namespace pickcell::cell::commissioning_test
