// StateStore on a real directory: accept and rollback move whole files (the previous one keeps
// the old bytes), taught grasps round-trip and bad grasps.yaml names its key; cellCalibration
// takes what the cell needs from a calibration record.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "calibration/calibration_file.hpp"
#include "cell/state_store.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::cell {
namespace {

namespace fs = std::filesystem;
using geometry::Transform;
using pickcell::testing::TempDir;

std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// An eye-to-hand record; `x_mm` tells records apart.
calibration::CalibrationRecord record(double x_mm) {
  calibration::CalibrationRecord r;
  r.mount = calibration::Mount::kEyeToHand;
  r.robot_T_camera = geometry::fromXyzMmRpyDeg({x_mm, 12.5, 820.25, 178.5, 1.25, 91});
  r.robot_T_target = geometry::fromXyzMmRpyDeg({-50, -75, 20, 180, 0, 0});
  r.camera = pickcell::testing::smallCamera();
  r.camera.calibrated = true;
  r.rms_px = 0.12;
  r.total = 20;
  r.detected = 20;
  r.used = 19;
  r.outliers = 1;
  r.camera_sigma_mm = 0.08;
  r.camera_sigma_deg = 0.004;
  r.dataset = "/var/lib/pickcell/capture";
  return r;
}

double cameraX(const calibration::CalibrationRecord& r) {
  return r.robot_T_camera.translation().x();
}

TEST(StateStore, AcceptWithoutAnActiveCalibrationWritesItAndNoPrevious) {
  TempDir dir;
  StateStore store(dir / "state");  // created by accept
  EXPECT_EQ(store.activeFile(), dir / "state/calibration.yaml");
  EXPECT_EQ(store.previousFile(), dir / "state/calibration.previous.yaml");
  EXPECT_EQ(store.graspsFile(), dir / "state/grasps.yaml");
  EXPECT_EQ(store.captureDirectory(), dir / "state/capture");
  EXPECT_FALSE(store.readActive().has_value());
  EXPECT_FALSE(store.hasPrevious());
  store.accept(record(500));
  EXPECT_FALSE(store.hasPrevious());
  const auto active = store.readActive();
  ASSERT_TRUE(active.has_value());
  EXPECT_NEAR(cameraX(*active), 500, 1e-9);
  EXPECT_LT(geometry::rotationAngleDeg(active->robot_T_camera, record(500).robot_T_camera), 1e-9);
  EXPECT_LT(geometry::translationDistance(active->robot_T_target, record(500).robot_T_target),
            1e-9);
  EXPECT_EQ(active->camera.width, 640);
  // An ordinary calibration file.
  EXPECT_NEAR(cameraX(calibration::readCalibrationFile(store.activeFile())), 500, 1e-9);
}

TEST(StateStore, AcceptOverAnActiveOneKeepsItsBytesAsThePrevious) {
  TempDir dir;
  StateStore store(dir.path());
  store.accept(record(500));
  const std::string first = readFile(store.activeFile());
  store.accept(record(510));
  ASSERT_TRUE(store.hasPrevious());
  EXPECT_EQ(readFile(store.previousFile()), first);
  EXPECT_NEAR(cameraX(*store.readActive()), 510, 1e-9);
  const std::string second = readFile(store.activeFile());
  store.accept(record(520));
  EXPECT_EQ(readFile(store.previousFile()), second);
  EXPECT_NEAR(cameraX(*store.readActive()), 520, 1e-9);
}

TEST(StateStore, RollbackSwapsActiveAndPreviousAndTwiceIsBack) {
  TempDir dir;
  StateStore store(dir.path());
  store.accept(record(500));
  store.accept(record(510));
  const std::string a = readFile(store.activeFile());
  const std::string p = readFile(store.previousFile());
  const calibration::CalibrationRecord back = store.rollback();
  EXPECT_NEAR(cameraX(back), 500, 1e-9);
  EXPECT_EQ(readFile(store.activeFile()), p);
  EXPECT_EQ(readFile(store.previousFile()), a);
  EXPECT_NEAR(cameraX(*store.readActive()), 500, 1e-9);
  EXPECT_NEAR(cameraX(store.rollback()), 510, 1e-9);
  EXPECT_EQ(readFile(store.activeFile()), a);
  EXPECT_EQ(readFile(store.previousFile()), p);
}

TEST(StateStore, RollbackWithoutAPreviousThrowsAndChangesNothing) {
  TempDir dir;
  StateStore store(dir.path());
  EXPECT_THROW(store.rollback(), InputError);
  store.accept(record(500));
  const std::string a = readFile(store.activeFile());
  try {
    store.rollback();
    ADD_FAILURE() << "rollback without a previous calibration did not throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("calibration.previous.yaml"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(readFile(store.activeFile()), a);
  EXPECT_FALSE(store.hasPrevious());
}

// The configuration's calibration in service at the first accept is kept (a marked copy), so that
// rollback returns to it; while the copy is active, the configuration's file is in service.
TEST(StateStore, TheConfigurationsCalibrationIsKeptForRollback) {
  TempDir dir;
  const fs::path configured = dir / "etc/calibration.yaml";
  fs::create_directories(configured.parent_path());
  calibration::writeCalibrationFile(configured, record(480));
  const std::string configured_bytes = readFile(configured);
  StateStore store(dir / "state");
  EXPECT_FALSE(StateStore::keptConfiguration(store.previousFile()).has_value());  // none yet
  EXPECT_EQ(store.accept(record(500), configured), "");
  ASSERT_TRUE(store.hasPrevious());
  EXPECT_EQ(StateStore::keptConfiguration(store.previousFile()), configured);
  const std::string kept = readFile(store.previousFile());
  EXPECT_EQ(kept.substr(kept.size() - configured_bytes.size()), configured_bytes);
  EXPECT_NEAR(cameraX(calibration::readCalibrationFile(store.previousFile())), 480, 1e-9);
  EXPECT_FALSE(StateStore::keptConfiguration(store.activeFile()).has_value());

  EXPECT_NEAR(cameraX(store.rollback()), 480, 1e-9);
  EXPECT_EQ(readFile(store.activeFile()), kept);
  EXPECT_FALSE(store.readActive().has_value()) << "the configuration's file is in service";
  // An accept now keeps the copy again (it is what is in service), not the file as it is now.
  calibration::writeCalibrationFile(configured, record(490));
  EXPECT_EQ(store.accept(record(510), configured), "");
  EXPECT_EQ(readFile(store.previousFile()), kept);
  EXPECT_NEAR(cameraX(*store.readActive()), 510, 1e-9);
}

TEST(StateStore, AcceptWithNothingToKeepLeavesNoPrevious) {
  TempDir dir;
  StateStore store(dir.path());
  // A previous file left over (its active one removed by hand) was not in service.
  calibration::writeCalibrationFile(store.previousFile(), record(470));
  EXPECT_EQ(store.accept(record(500)), "");
  EXPECT_FALSE(store.hasPrevious());
  // The configuration's file cannot be read: accepted, without a previous, and said why.
  fs::remove(store.activeFile());
  const std::string problem = store.accept(record(510), dir / "missing.yaml");
  EXPECT_NE(problem.find("missing.yaml"), std::string::npos) << problem;
  EXPECT_FALSE(store.hasPrevious());
  EXPECT_NEAR(cameraX(*store.readActive()), 510, 1e-9);
}

TEST(StateStore, AnEyeInHandActiveFileIsRefusedNamingMount) {
  TempDir dir;
  StateStore store(dir.path());
  calibration::CalibrationRecord hand = record(500);
  hand.mount = calibration::Mount::kEyeInHand;
  calibration::writeCalibrationFile(store.activeFile(), hand);
  try {
    store.readActive();
    ADD_FAILURE() << "an eye-in-hand calibration was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "mount") << e.what();
    EXPECT_EQ(e.file(), store.activeFile().string());
  }
  // So is an unreadable one (a file that exists but is no calibration).
  std::ofstream(store.activeFile()) << "format: nonsense\n";
  EXPECT_THROW(store.readActive(), InputError);
}

TEST(StateStore, GraspsRoundTripAndAreEmptyWithoutTheFile) {
  TempDir dir;
  StateStore store(dir / "state");
  EXPECT_TRUE(store.readGrasps().empty());
  const std::map<std::uint16_t, Transform> grasps{
      {0, geometry::fromXyzMmRpyDeg({99.125, 54, -120, 0, 0, 0})},
      {7, geometry::fromXyzMmRpyDeg({40.3333333333, 54.1, -150.2, 3.5, -2.25, 90.125})},
      {65535, geometry::fromXyzMmRpyDeg({-1e-3, 0.5, -80, 179.75, 0.5, -33})}};
  store.writeGrasps(grasps);
  const auto back = store.readGrasps();
  ASSERT_EQ(back.size(), 3u);
  for (const auto& [job, pose] : grasps) {
    ASSERT_TRUE(back.count(job)) << job;
    EXPECT_LT(geometry::translationDistance(back.at(job), pose), 1e-9) << job;
    EXPECT_LT(geometry::rotationAngleDeg(back.at(job), pose), 1e-9) << job;
  }
  store.writeGrasps({});
  EXPECT_TRUE(store.readGrasps().empty());
}

// The key named by readGrasps for a grasps.yaml `text`.
std::string graspsKey(const std::string& text) {
  TempDir dir;
  dir.write("grasps.yaml", text);
  try {
    StateStore(dir.path()).readGrasps();
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("grasps.yaml"), std::string::npos) << e.what();
    return e.key();
  }
  return "(accepted)";
}

TEST(StateStore, BadGraspsFileThrowsNamingTheKey) {
  const std::string good = "  - job: 1\n    work_T_flange: {x: 1, y: 2, z: 3}\n";
  EXPECT_EQ(graspsKey("grasps:\n" + good), "(accepted)");
  EXPECT_EQ(graspsKey("grasps:\n" + good + "extra: 1\n"), "extra");
  EXPECT_EQ(graspsKey("grasps:\n" + good + "    speed: 3\n"), "grasps[0].speed");
  EXPECT_EQ(graspsKey("grasps:\n" + good + "  - job: 70000\n    work_T_flange: {x: 1}\n"),
            "grasps[1].job");
  EXPECT_EQ(graspsKey("grasps:\n  - job: -1\n    work_T_flange: {x: 1}\n"), "grasps[0].job");
  EXPECT_EQ(graspsKey("grasps: {job: 1}\n"), "grasps");
  EXPECT_EQ(graspsKey("grasps:\n  - work_T_flange: {x: 1}\n"), "grasps[0].job");
  const std::string skewed =
      "  - job: 2\n    work_T_flange: {matrix: [1, 0.5, 0, 0, 0, 1, 0, 0, "
      "0, 0, 1, 0, 0, 0, 0, 1]}\n";
  EXPECT_NE(graspsKey("grasps:\n" + skewed).find("grasps[0].work_T_flange"), std::string::npos);
}

TEST(StateStore, CellCalibrationCarriesTheTransformsAndTheSigmas) {
  calibration::CalibrationRecord r = record(500);
  const CellCalibration c = cellCalibration(r, "/state/calibration.yaml");
  EXPECT_TRUE(c.base_T_camera.isApprox(r.robot_T_camera, 1e-15));
  ASSERT_TRUE(c.flange_T_target.has_value());
  EXPECT_TRUE(c.flange_T_target->isApprox(r.robot_T_target, 1e-15));
  EXPECT_EQ(c.camera.fx, r.camera.fx);
  EXPECT_EQ(c.file, "/state/calibration.yaml");
  // Without per-axis sigmas: not known. sqrt(trace) (uncertainty.camera_mm) is not the largest
  // per-axis sigma that calib_sigma_* and the status page give.
  EXPECT_EQ(c.sigma_mm, 0.0);
  EXPECT_EQ(c.sigma_deg, 0.0);
  // Read from a file with uncertainty.camera_axes_*: their largest (mm, deg).
  Eigen::Matrix<double, 6, 1> axes;
  axes << 0.04, 0.01, 0.07, 0.002, 0.006, 0.001;
  r.camera_axis_sigma = axes;
  const CellCalibration from_file = cellCalibration(r, "x");
  EXPECT_EQ(from_file.sigma_mm, 0.07);
  EXPECT_EQ(from_file.sigma_deg, 0.006);
  // Right after a solve: the largest per-axis sigma.
  r.camera_covariance.available = true;
  r.camera_covariance.sigma << 0.02, 0.05, 0.03, 0.001, 0.003, 0.002;
  const CellCalibration solved = cellCalibration(r, "x");
  EXPECT_DOUBLE_EQ(solved.sigma_mm, 0.05);
  EXPECT_DOUBLE_EQ(solved.sigma_deg, 0.003);

  r.mount = calibration::Mount::kEyeInHand;
  try {
    cellCalibration(r, "/state/calibration.yaml");
    ADD_FAILURE() << "eye-in-hand accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "mount");
    EXPECT_EQ(e.file(), "/state/calibration.yaml");
  }
}

// A record right after a solve: per-axis sigmas (tx, ty, tz mm; rx, ry, rz deg) whose maxima
// are on different axes than their sqrt(trace) totals would suggest.
calibration::CalibrationRecord solvedRecord(double x_mm, double scale) {
  calibration::CalibrationRecord r = record(x_mm);
  r.camera_covariance.available = true;
  r.camera_covariance.sigma << 0.021 * scale, 0.0537 * scale, 0.0313 * scale, 0.0011 * scale,
      0.0031 * scale, 0.0023 * scale;
  return r;
}

// What the cell shows after a restart (the active file read again) or a rollback (the previous
// file read) is the largest per-axis sigma of the solve, kept in the file; a file without the
// per-axis keys gives 0 (not known), not the sqrt(trace) it keeps.
TEST(StateStore, TheSigmaInServiceIsReadBackFromTheFile) {
  TempDir dir;
  StateStore store(dir.path());
  store.accept(solvedRecord(500, 1.0));
  store.accept(solvedRecord(510, 2.0));
  const CellCalibration restarted = cellCalibration(*store.readActive(), "restart");
  EXPECT_EQ(restarted.sigma_mm, 2.0 * 0.0537);
  EXPECT_EQ(restarted.sigma_deg, 2.0 * 0.0031);
  const CellCalibration rolled_back = cellCalibration(store.rollback(), "rollback");
  EXPECT_EQ(rolled_back.sigma_mm, 0.0537);
  EXPECT_EQ(rolled_back.sigma_deg, 0.0031);

  store.accept(record(520));  // no covariance: the file has no per-axis keys
  const calibration::CalibrationRecord unknown = *store.readActive();
  ASSERT_FALSE(unknown.camera_axis_sigma.has_value());
  ASSERT_GT(unknown.camera_sigma_mm, 0.0);
  const CellCalibration without = cellCalibration(unknown, "old");
  EXPECT_EQ(without.sigma_mm, 0.0);
  EXPECT_EQ(without.sigma_deg, 0.0);
}

}  // namespace
}  // namespace pickcell::cell
