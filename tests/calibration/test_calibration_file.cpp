// The calibration file: write/read round trip (also of the per-axis sigmas), atomic replacement,
// strict reading, and the JSON form of the same document.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>

#include "calibration/calibration_file.hpp"
#include "calibration/covariance.hpp"
#include "io/atomic_file.hpp"
#include "calibration/report.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;

using pickcell::testing::TempDir;

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

CalibrationRecord sampleRecord(Mount mount) {
  CalibrationRecord r;
  r.mount = mount;
  r.robot_T_camera = geometry::fromXyzMmRpyDeg({954.0123456789, -51.2, 476.2, -97.1, 1.3, 179.9});
  r.robot_T_target = geometry::fromXyzMmRpyDeg({0.1, 2.0 / 3.0, 55.5, 0, 90, 12});  // gimbal lock
  r.camera.width = 640;
  r.camera.height = 480;
  r.camera.fx = 607.5931396484375;
  r.camera.fy = 607.574951171875;
  r.camera.cx = 323.46282958984375;
  r.camera.cy = 243.25529479980469;
  r.camera.distortion = {-0.1, 0.02, 1e-4, -2e-4, 1e-300};
  r.camera.calibrated = true;
  r.intrinsics_mode = IntrinsicsMode::kRefine;
  r.rms_px = 0.1234;
  r.total = 5;
  r.detected = 4;
  r.used = 3;
  r.outliers = 1;
  r.robot_sigma_mm = 0.1;
  r.robot_sigma_deg = 0.02;
  r.camera_sigma_mm = 0.3;
  r.camera_sigma_deg = 0.01;
  r.solve_seconds = 1.5;
  r.iterations = 17;
  r.dataset = "/data/cell 1";
  r.samples = {
      {"a.png", SampleStatus::kUsed, "", 0.1, 0.3, 0.05, 0.01, 1.2},
      {"quote\" back\\slash\ttab\nnewline\x01.png", SampleStatus::kOutlier, "6.5 sigma", 2.0, 5.0,
       3.0, 0.5, 6.5},
      {"caf\xC3\xA9.png", SampleStatus::kUsed, "", 0.1, 0.2, 0.0, 0.0, 0.1},
      {"bad\xFFutf8.png", SampleStatus::kRejected, "target not found", 0, 0, 0, 0, 0},
      {"d.png", SampleStatus::kUsed, "", 0.1, 0.2, 0.0, 0.0, 0.1},
  };
  return r;
}

TEST(CalibrationFile, RoundTripIsExact) {
  TempDir dir;
  for (Mount mount : {Mount::kEyeToHand, Mount::kEyeInHand}) {
    const CalibrationRecord r = sampleRecord(mount);
    const fs::path file = dir.path() / "calibration.yaml";
    writeCalibrationFile(file, r);
    const CalibrationRecord b = readCalibrationFile(file);
    EXPECT_EQ(b.mount, mount);
    // Numbers are written exactly; reading re-orthonormalises, which moves the last bit only.
    EXPECT_LT((b.robot_T_camera.matrix() - r.robot_T_camera.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((b.robot_T_target.matrix() - r.robot_T_target.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(b.camera.width, 640);
    EXPECT_EQ(b.camera.fx, r.camera.fx);
    EXPECT_EQ(b.camera.cy, r.camera.cy);
    EXPECT_EQ(b.camera.distortion, r.camera.distortion);
    EXPECT_TRUE(b.camera.calibrated);
    EXPECT_EQ(b.intrinsics_mode, IntrinsicsMode::kRefine);
    EXPECT_EQ(b.rms_px, r.rms_px);
    EXPECT_EQ(b.total, 5);
    EXPECT_EQ(b.detected, 4);
    EXPECT_EQ(b.used, 3);
    EXPECT_EQ(b.outliers, 1);
    EXPECT_EQ(b.robot_sigma_deg, 0.02);
    EXPECT_EQ(b.camera_sigma_mm, 0.3);
    EXPECT_EQ(b.iterations, 17);
    EXPECT_EQ(b.dataset, r.dataset);
    ASSERT_EQ(b.samples.size(), r.samples.size());
    EXPECT_EQ(b.samples[1].image, r.samples[1].image);  // escapes survive
    EXPECT_EQ(b.samples[1].status, SampleStatus::kOutlier);
    EXPECT_EQ(b.samples[1].reason, "6.5 sigma");
    EXPECT_EQ(b.samples[1].correction_mm, 3.0);
    EXPECT_EQ(b.samples[2].image, "caf\xC3\xA9.png");
    EXPECT_EQ(b.samples[3].image, "bad\xEF\xBF\xBDutf8.png");  // invalid byte -> U+FFFD
    EXPECT_EQ(b.samples[3].status, SampleStatus::kRejected);
    EXPECT_EQ(b.samples[3].reason, "target not found");
    // The mount decides the key names.
    const std::string text = readText(file);
    EXPECT_NE(text.find(mount == Mount::kEyeToHand ? "base_T_camera:" : "flange_T_camera:"),
              std::string::npos);
  }
  // No temporary files left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) {
    ++files;
    EXPECT_EQ(e.path().filename(), "calibration.yaml");
  }
  EXPECT_EQ(files, 1);
}

// A solve's covariance of robot_T_camera with correlations and unround sigmas (mm, rad).
LabelledCovariance solvedCovariance(Mount mount) {
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Identity();
  a.diagonal() << 0.021, 0.0537, 0.0313, 1.7e-5, 4.3e-5, 2.9e-5;
  a(2, 0) = 0.011;
  a(4, 1) = 2e-5;
  const PoseCovariance covariance = a * a.transpose();
  const bool eye_to_hand = mount == Mount::kEyeToHand;
  return labelCovariance(covariance, eye_to_hand ? "base_T_camera" : "flange_T_camera",
                         eye_to_hand ? "base" : "flange");
}

// The per-axis sigmas of the solve are kept: read back they equal the covariance's, exactly, and
// a record read from a file is written again with them.
TEST(CalibrationFile, PerAxisSigmasRoundTrip) {
  TempDir dir;
  for (Mount mount : {Mount::kEyeToHand, Mount::kEyeInHand}) {
    CalibrationRecord r = sampleRecord(mount);
    r.camera_covariance = solvedCovariance(mount);
    ASSERT_TRUE(r.camera_covariance.available);
    const fs::path file = dir.path() / "calibration.yaml";
    writeCalibrationFile(file, r);
    const CalibrationRecord b = readCalibrationFile(file);
    EXPECT_FALSE(b.camera_covariance.available);
    ASSERT_TRUE(b.camera_axis_sigma.has_value());
    for (int k = 0; k < 6; ++k) {
      EXPECT_EQ((*b.camera_axis_sigma)(k), r.camera_covariance.sigma(k)) << k;
    }
    EXPECT_EQ(b.camera_sigma_mm, 0.3);  // the totals stay as they were
    EXPECT_EQ(b.camera_sigma_deg, 0.01);
    const std::string text = readText(file);
    EXPECT_NE(
        text.find("\nuncertainty:\n  camera_mm: 0.3\n  camera_deg: 0.01\n  camera_axes_mm: ["),
        std::string::npos)
        << text;
    EXPECT_NE(text.find("\n  camera_axes_deg: ["), std::string::npos) << text;
    // calibrate --json has the same document.
    const YAML::Node json = YAML::Load(report::toJson(report::calibrationDocument(r)));
    ASSERT_EQ(json["uncertainty"]["camera_axes_deg"].size(), 3u);
    EXPECT_EQ(json["uncertainty"]["camera_axes_deg"][1].as<double>(), r.camera_covariance.sigma(4));
    // Read back and written again: the same uncertainty block (the transforms may move in the
    // last bit, re-orthonormalised on reading).
    const fs::path again = dir.path() / "again.yaml";
    writeCalibrationFile(again, b);
    const auto block = [](const std::string& t) {
      const std::size_t from = t.find("\nuncertainty:");
      return t.substr(from, t.find("\nsolver:") - from);
    };
    EXPECT_EQ(block(readText(again)), block(text));
    EXPECT_NE(block(text).find("camera_axes_deg"), std::string::npos);
  }
}

// Without a covariance (the solve could not compute one) the keys are left out, and a file
// without them reads as not known.
TEST(CalibrationFile, NoCovarianceNoPerAxisSigmas) {
  TempDir dir;
  const fs::path file = dir.path() / "calibration.yaml";
  writeCalibrationFile(file, sampleRecord(Mount::kEyeToHand));
  EXPECT_EQ(readText(file).find("camera_axes"), std::string::npos);
  EXPECT_FALSE(readCalibrationFile(file).camera_axis_sigma.has_value());
}

TEST(CalibrationFile, FailedWriteLeavesNothingAndKeepsTheOldFile) {
  TempDir dir;
  EXPECT_THROW(
      writeCalibrationFile(dir.path() / "missing-dir" / "c.yaml", sampleRecord(Mount::kEyeToHand)),
      InputError);
  EXPECT_FALSE(fs::exists(dir.path() / "missing-dir"));
  fs::create_directory(dir.path() / "adir");
  EXPECT_THROW(writeCalibrationFile(dir.path() / "adir", sampleRecord(Mount::kEyeToHand)),
               InputError);
  EXPECT_TRUE(fs::is_directory(dir.path() / "adir"));
  EXPECT_TRUE(fs::is_empty(dir.path() / "adir"));

  // Replacing works and keeps the old file's permissions.
  const fs::path file = dir.path() / "c.yaml";
  std::ofstream(file) << "old";
  fs::permissions(file, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  io::writeFileAtomically(file, "new content\n");
  EXPECT_EQ(readText(file), "new content\n");
  EXPECT_EQ(fs::status(file).permissions(),
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
}

void expectReadError(const std::string& text, int line, const std::string& key,
                     const std::string& fragment) {
  TempDir dir;
  const fs::path file = dir.path() / "calibration.yaml";
  std::ofstream(file) << text;
  try {
    readCalibrationFile(file);
    ADD_FAILURE() << "no error for: " << fragment;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), file.string());
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << e.what();
    }
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

const std::string kCamera =
    "camera: {width: 640, height: 480, fx: 600, fy: 600, cx: 320, cy: 240, "
    "distortion: [0, 0, 0, 0, 0], calibrated: true}\n";
const std::string kIdentity = "{matrix: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}";

TEST(CalibrationFile, MinimalHandWrittenFileReads) {
  TempDir dir;
  const fs::path file = dir.path() / "c.yaml";
  std::ofstream(file) << "format: pickcell-calibration-1\nmount: eye_to_hand\n"
                      << "base_T_camera: {xyz_mm_rpy_deg: {x: 1000, y: 0, z: 500, roll: 180, "
                         "pitch: 0, yaw: 0}}\n"
                      << "flange_T_target: " << kIdentity << "\n"
                      << kCamera;
  const CalibrationRecord r = readCalibrationFile(file);
  EXPECT_NEAR(r.robot_T_camera.translation().x(), 1000, 1e-12);
  EXPECT_NEAR(r.robot_T_camera.linear()(2, 2), -1, 1e-12);
  EXPECT_TRUE(r.samples.empty());
}

// Files written before the per-axis sigmas (uncertainty with the totals only) and the shipped
// simulated cell's calibration still load.
TEST(CalibrationFile, FilesWithoutPerAxisSigmasLoad) {
  TempDir dir;
  const fs::path file = dir.path() / "c.yaml";
  std::ofstream(file) << "format: pickcell-calibration-1\nmount: eye_to_hand\n"
                      << "base_T_camera: " << kIdentity << "\nflange_T_target: " << kIdentity
                      << "\n"
                      << kCamera << "uncertainty:\n  camera_mm: 0.085\n  camera_deg: 0.004\n";
  const CalibrationRecord r = readCalibrationFile(file);
  EXPECT_EQ(r.camera_sigma_mm, 0.085);
  EXPECT_EQ(r.camera_sigma_deg, 0.004);
  EXPECT_FALSE(r.camera_axis_sigma.has_value());
  const CalibrationRecord shipped =
      readCalibrationFile(fs::path(PICKCELL_SOURCE_DIR) / "config/sim-calibration.yaml");
  EXPECT_EQ(shipped.mount, Mount::kEyeToHand);
}

TEST(CalibrationFile, BadPerAxisSigmasNameTheirKey) {
  const std::string head =
      "format: pickcell-calibration-1\nmount: eye_to_hand\nbase_T_camera: " + kIdentity +
      "\nflange_T_target: " + kIdentity + "\n" + kCamera +
      "uncertainty:\n  camera_mm: 0.1\n  camera_deg: 0.01\n";
  const std::string deg = "  camera_axes_deg: [0.001, 0.002, 0.003]\n";
  expectReadError(head + "  camera_axes_mm: [0.02, 0.05]\n" + deg, 9, "uncertainty.camera_axes_mm",
                  "has 2 entries, expected a list of 3 numbers");
  expectReadError(head + "  camera_axes_mm: [0.02, 0.05, 0.03, 0]\n" + deg, 9,
                  "uncertainty.camera_axes_mm", "has 4 entries");
  expectReadError(head + "  camera_axes_mm: [0.02, -0.05, 0.03]\n" + deg, 9,
                  "uncertainty.camera_axes_mm", "negative");
  expectReadError(head + "  camera_axes_mm: 0.05\n" + deg, 9, "uncertainty.camera_axes_mm",
                  "expected a list of 3 numbers");
  expectReadError(head + "  camera_axes_mm: [0.02, 0.05, 0.03]\n  camera_axes_deg: [0, -1e-3, 0]\n",
                  10, "uncertainty.camera_axes_deg", "negative");
  // One without the other is an edit gone half way.
  expectReadError(head + deg, -1, "uncertainty.camera_axes_mm", "come together");
  expectReadError(head + "  camera_axes_mm: [0.02, 0.05, 0.03]\n", -1,
                  "uncertainty.camera_axes_deg", "come together");
  expectReadError(head + "  camera_axes: [0.02, 0.05, 0.03]\n", 9, "uncertainty.camera_axes",
                  "not a known key");
}

TEST(CalibrationFile, StrictReading) {
  const std::string head = "format: pickcell-calibration-1\nmount: eye_to_hand\n";
  expectReadError("format: other\n", 1, "format", "expected 'pickcell-calibration-1'");
  expectReadError("format: pickcell-calibration-1\nmount: fixed\n", 2, "mount",
                  "expected eye_to_hand");
  expectReadError(head + "flange_T_target: " + kIdentity + "\n" + kCamera, 1, "base_T_camera",
                  "is missing");
  // The eye-in-hand key in an eye-to-hand file is unknown there.
  expectReadError(head + "flange_T_camera: " + kIdentity + "\n", 3, "flange_T_camera",
                  "not a known key");
  expectReadError(head + "base_T_camera: {matrix: [1,0,0,0, 0,1,0,0, 0,0,1,0]}\n", 3,
                  "base_T_camera.matrix", "has 12 entries, expected a list of 16 numbers");
  expectReadError(head + "base_T_camera: {matrix: [1,0,0,0, 0,1,0,0, 0,0,3,0, 0,0,0,1]}\n", 3,
                  "base_T_camera.matrix", "not a rigid transform");
  expectReadError(head +
                      "base_T_camera: {matrix: [1,0,0,5, 0,1,0,0, 0,0,1,0, 0,0,0,1], "
                      "xyz_mm_rpy_deg: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}}\n",
                  3, "base_T_camera.xyz_mm_rpy_deg", "disagrees with 'matrix'");
  expectReadError(head + "base_T_camera: " + kIdentity + "\nflange_T_target: " + kIdentity +
                      "\ncamera: {width: 640}\n",
                  5, "camera.height", "is missing");
  expectReadError(head + "base_T_camera: " + kIdentity + "\nflange_T_target: " + kIdentity + "\n" +
                      kCamera + "samples:\n  - {image: a.png, status: maybe}\n",
                  7, "samples[0].status", "expected used, outlier or rejected");
}

TEST(Report, JsonHasTheSameContentAndParses) {
  const CalibrationRecord r = sampleRecord(Mount::kEyeToHand);
  const std::string json = report::toJson(report::calibrationDocument(r));
  const YAML::Node doc = YAML::Load(json);  // JSON is YAML; yaml-cpp parses it
  EXPECT_EQ(doc["mount"].as<std::string>(), "eye_to_hand");
  ASSERT_TRUE(doc["base_T_camera"]["matrix"].IsSequence());
  EXPECT_EQ(doc["base_T_camera"]["matrix"].size(), 16u);
  EXPECT_EQ(doc["base_T_camera"]["matrix"][3].as<double>(), r.robot_T_camera.matrix()(0, 3));
  for (const char* key : {"x", "y", "z", "roll", "pitch", "yaw"}) {
    EXPECT_TRUE(doc["flange_T_target"]["xyz_mm_rpy_deg"][key].IsScalar()) << key;
  }
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy", "distortion", "calibrated"}) {
    EXPECT_TRUE(doc["camera"][key].IsDefined()) << key;
  }
  EXPECT_EQ(doc["counts"]["outliers"].as<int>(), 1);
  EXPECT_EQ(doc["rms_px"].as<double>(), 0.1234);
  EXPECT_EQ(doc["samples"].size(), 5u);
  EXPECT_EQ(doc["samples"][1]["image"].as<std::string>(), r.samples[1].image);
  EXPECT_EQ(doc["samples"][1]["status"].as<std::string>(), "outlier");
  // Strict JSON: no raw control characters anywhere, no NaN/Infinity tokens.
  for (char c : json) EXPECT_FALSE(static_cast<unsigned char>(c) < 0x20 && c != '\n');
}

TEST(Report, NonFiniteNumbersBecomeNull) {
  report::Document v = {{"a", std::numeric_limits<double>::quiet_NaN()},
                        {"b", std::numeric_limits<double>::infinity()},
                        {"c", -0.0},
                        {"d", 1e-300}};
  const std::string json = report::toJson(v);
  EXPECT_EQ(json.find("nan"), std::string::npos);
  EXPECT_EQ(json.find("inf"), std::string::npos);
  const YAML::Node doc = YAML::Load(json);
  EXPECT_TRUE(doc["a"].IsNull());
  EXPECT_TRUE(doc["b"].IsNull());
  EXPECT_EQ(doc["c"].as<double>(), 0.0);
  EXPECT_EQ(doc["d"].as<double>(), 1e-300);
  EXPECT_EQ(report::numberText(-0.0), "0");
  EXPECT_EQ(report::numberText(1e-4), "1e-04");
}

CalibrationRecord smallRecord() {
  CalibrationRecord r;
  r.robot_T_camera = geometry::fromValues(
      geometry::PoseConvention::kMatrix,
      std::vector<double>{1, 0, 0, 1000.5, 0, -1, 0, -0.25, 0, 0, -1, 500, 0, 0, 0, 1});
  r.camera.width = 640;
  r.camera.height = 480;
  r.camera.fx = 600.125;
  r.camera.fy = 600;
  r.camera.cx = 320;
  r.camera.cy = 240;
  r.camera.distortion = {-0.1, 0.02, 1e-4, 0, 0};
  r.camera.calibrated = true;
  r.rms_px = 0.0123;
  r.total = 3;
  r.detected = 2;
  r.used = 1;
  r.outliers = 1;
  r.robot_sigma_mm = 0.1;
  r.robot_sigma_deg = 0.02;
  r.solve_seconds = 1.5;
  r.iterations = 7;
  r.dataset = "/data/cell 1";
  r.samples = {{"a.png", SampleStatus::kUsed, "", 0.01, 0.03, 0.05, 0.001, 0.5},
               {"b \"1\".png", SampleStatus::kOutlier, "robot pose inconsistent (6.5 sigma)", 2, 5,
                3, 0.5, 6.5},
               {"c.png", SampleStatus::kRejected, "target not found"}};
  return r;
}

// The exact text of the calibration file and of `calibrate --json` for smallRecord(), as the
// writers produced it before they moved to io/: key order, layout and number format are part of
// the format.
const char* const kSmallYaml =
    R"text(# pickcell calibration file. Transforms a_T_b: pose of frame b in frame a, mm and deg;
# 'matrix' is authoritative (row-major 4x4), xyz_mm_rpy_deg is R = Rz(yaw) Ry(pitch) Rx(roll).
format: "pickcell-calibration-1"
mount: "eye_to_hand"
base_T_camera:
  matrix: [1, 0, 0, 1000.5, 0, -1, 0, -0.25, 0, 0, -1, 500, 0, 0, 0, 1]
  xyz_mm_rpy_deg: {x: 1000.5, y: -0.25, z: 500, roll: 180, pitch: 0, yaw: 0}
flange_T_target:
  matrix: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
  xyz_mm_rpy_deg: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}
camera:
  width: 640
  height: 480
  fx: 600.125
  fy: 600
  cx: 320
  cy: 240
  distortion: [-0.1, 0.02, 1e-04, 0, 0]
  calibrated: true
intrinsics_mode: "fixed"
rms_px: 0.0123
counts:
  total: 3
  detected: 2
  used: 1
  outliers: 1
robot_sigma:
  mm: 0.1
  deg: 0.02
uncertainty:
  camera_mm: 0
  camera_deg: 0
solver:
  seconds: 1.5
  iterations: 7
dataset: "/data/cell 1"
samples:
  - {image: "a.png", status: "used", rms_px: 0.01, max_px: 0.03, correction_mm: 0.05, correction_deg: 0.001, error_sigma: 0.5}
  - {image: "b \"1\".png", status: "outlier", reason: "robot pose inconsistent (6.5 sigma)", rms_px: 2, max_px: 5, correction_mm: 3, correction_deg: 0.5, error_sigma: 6.5}
  - {image: "c.png", status: "rejected", reason: "target not found"}
)text";

const char* const kSmallJson = R"text({
  "format": "pickcell-calibration-1",
  "mount": "eye_to_hand",
  "base_T_camera": {
    "matrix": [1, 0, 0, 1000.5, 0, -1, 0, -0.25, 0, 0, -1, 500, 0, 0, 0, 1],
    "xyz_mm_rpy_deg": {
      "x": 1000.5,
      "y": -0.25,
      "z": 500,
      "roll": 180,
      "pitch": 0,
      "yaw": 0
    }
  },
  "flange_T_target": {
    "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1],
    "xyz_mm_rpy_deg": {
      "x": 0,
      "y": 0,
      "z": 0,
      "roll": 0,
      "pitch": 0,
      "yaw": 0
    }
  },
  "camera": {
    "width": 640,
    "height": 480,
    "fx": 600.125,
    "fy": 600,
    "cx": 320,
    "cy": 240,
    "distortion": [-0.1, 0.02, 1e-04, 0, 0],
    "calibrated": true
  },
  "intrinsics_mode": "fixed",
  "rms_px": 0.0123,
  "counts": {
    "total": 3,
    "detected": 2,
    "used": 1,
    "outliers": 1
  },
  "robot_sigma": {
    "mm": 0.1,
    "deg": 0.02
  },
  "uncertainty": {
    "camera_mm": 0,
    "camera_deg": 0
  },
  "solver": {
    "seconds": 1.5,
    "iterations": 7
  },
  "dataset": "/data/cell 1",
  "samples": [
    {
      "image": "a.png",
      "status": "used",
      "rms_px": 0.01,
      "max_px": 0.03,
      "correction_mm": 0.05,
      "correction_deg": 0.001,
      "error_sigma": 0.5
    },
    {
      "image": "b \"1\".png",
      "status": "outlier",
      "reason": "robot pose inconsistent (6.5 sigma)",
      "rms_px": 2,
      "max_px": 5,
      "correction_mm": 3,
      "correction_deg": 0.5,
      "error_sigma": 6.5
    },
    {
      "image": "c.png",
      "status": "rejected",
      "reason": "target not found"
    }
  ]
}
)text";

TEST(Report, CalibrationFileTextIsStable) {
  TempDir dir;
  const fs::path file = dir.path() / "c.yaml";
  writeCalibrationFile(file, smallRecord());
  EXPECT_EQ(readText(file), kSmallYaml);
  const std::string yaml = kSmallYaml;
  EXPECT_EQ(report::calibrationYaml(smallRecord()), yaml.substr(yaml.find("format:")));
}

TEST(Report, CalibrationJsonTextIsStable) {
  EXPECT_EQ(report::toJson(report::calibrationDocument(smallRecord())), kSmallJson);
}

TEST(Report, VerifyDocumentHasTheDocumentedKeys) {
  VerifyReport rep;
  rep.mode = "holdout";
  VerifiedSample s;
  s.image = "a.png";
  s.ok = true;
  s.error.x_mm = 0.5;
  s.error.position_mm = 0.5;
  VerifiedSample bad;
  bad.image = "b.png";
  bad.reason = "target not found";
  rep.samples = {s, bad};
  finishReport(rep);
  const YAML::Node doc = YAML::Load(report::toJson(report::verifyDocument(rep)));
  ASSERT_EQ(doc["samples"].size(), 1u);
  EXPECT_EQ(doc["samples"][0]["x"].as<double>(), 0.5);
  EXPECT_EQ(doc["skipped"][0]["reason"].as<std::string>(), "target not found");
  for (const char* group : {"max_abs", "rms"}) {
    for (const char* key : {"x", "y", "z", "roll", "pitch", "yaw", "position_mm", "rotation_deg"}) {
      EXPECT_TRUE(doc[group][key].IsScalar()) << group << "." << key;
    }
  }
  EXPECT_EQ(doc["max_abs"]["x"].as<double>(), 0.5);
  EXPECT_EQ(doc["count"].as<int>(), 1);
  const std::string table = report::verifyTable(rep);
  EXPECT_NE(table.find("skipped: target not found"), std::string::npos);
  EXPECT_NE(table.find("Yaw (deg)"), std::string::npos);
}

}  // namespace
}  // namespace pickcell::calibration
