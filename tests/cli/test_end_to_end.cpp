// calibrate + verify through the real binary: on a rendered synthetic cell with known truth, and
// on ViSP's two real hand-eye datasets via import-visp.
#include <cmath>
#include <iostream>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "geometry/pose_convention.hpp"
#include "support/run_pickcell.hpp"
#include "sim/synth_cell.hpp"

namespace pickcell::testing {
namespace {

namespace fs = std::filesystem;
using geometry::Transform;

Transform matrixOf(const YAML::Node& node) {
  std::vector<double> m;
  for (const auto& v : node["matrix"]) m.push_back(v.as<double>());
  return geometry::fromValues(geometry::PoseConvention::kMatrix, m);
}

void expectDocumentedCalibrationKeys(const YAML::Node& doc, const std::string& camera_key,
                                     const std::string& target_key) {
  for (const std::string& key : {camera_key, target_key}) {
    ASSERT_TRUE(doc[key].IsMap()) << key;
    EXPECT_EQ(doc[key]["matrix"].size(), 16u);
    for (const char* k : {"x", "y", "z", "roll", "pitch", "yaw"}) {
      EXPECT_TRUE(doc[key]["xyz_mm_rpy_deg"][k].IsScalar()) << key << "." << k;
    }
  }
  for (const char* k : {"width", "height", "fx", "fy", "cx", "cy", "distortion", "calibrated"}) {
    EXPECT_TRUE(doc["camera"][k].IsDefined()) << k;
  }
  EXPECT_TRUE(doc["camera"]["calibrated"].as<bool>());
  for (const char* k : {"rms_px", "counts", "robot_sigma", "uncertainty", "solver", "samples"}) {
    EXPECT_TRUE(doc[k].IsDefined()) << k;
  }
}

struct SynthRun {
  double camera_error_mm = 0;
  double camera_error_deg = 0;
  YAML::Node verify;
};

// Renders a small cell, calibrates on its calibration set and verifies on its validation set
// (recorded there with the true poses).
SynthRun calibrateSynthetic(geometry::Mount mount, int samples, std::uint64_t seed) {
  TempDir dir;
  sim::SceneConfig config;
  config.mount = mount;
  config.calibration_samples = samples;
  config.validation_samples = 8;
  config.seed = seed;
  sim::setImageSize(config, 640, 480);
  const sim::SyntheticCell cell = sim::generateCell(config);
  sim::writeDataset(cell, dir.path());

  const std::string calibration_file = (dir / "cal.yaml").string();
  const RunResult cal = runPickcell(
      {"calibrate", (dir / "calibration").string(), "--out", calibration_file, "--json"});
  SynthRun run;
  EXPECT_EQ(cal.exit_code, 0) << cal.err;
  if (cal.exit_code != 0) return run;
  const YAML::Node doc = YAML::Load(cal.out);
  const bool in_hand = mount == geometry::Mount::kEyeInHand;
  expectDocumentedCalibrationKeys(doc, in_hand ? "flange_T_camera" : "base_T_camera",
                                  in_hand ? "base_T_target" : "flange_T_target");
  // The JSON on stdout and the file hold the same result.
  const YAML::Node file = YAML::LoadFile(calibration_file);
  const std::string camera_key = in_hand ? "flange_T_camera" : "base_T_camera";
  EXPECT_TRUE(matrixOf(doc[camera_key]).isApprox(matrixOf(file[camera_key]), 1e-12));

  const Transform robot_T_camera = matrixOf(doc[camera_key]);
  run.camera_error_mm = geometry::translationDistance(robot_T_camera, cell.robot_T_camera);
  run.camera_error_deg = geometry::rotationAngleDeg(robot_T_camera, cell.robot_T_camera);
  // The gross pose outliers the generator planted are the ones reported.
  std::vector<int> flagged;
  for (std::size_t i = 0; i < doc["samples"].size(); ++i) {
    if (doc["samples"][i]["status"].as<std::string>() == "outlier") flagged.push_back(int(i));
  }
  EXPECT_EQ(flagged, cell.outlier_indices);
  EXPECT_EQ(doc["counts"]["total"].as<int>(), samples);

  const RunResult ver = runPickcell(
      {"verify", (dir / "validation").string(), "--calibration", calibration_file, "--json"});
  EXPECT_EQ(ver.exit_code, 0) << ver.err;
  if (ver.exit_code == 0) run.verify = YAML::Load(ver.out);
  return run;
}

TEST(EndToEnd, SyntheticEyeToHandReachesSubMillimetre) {
  const SynthRun run = calibrateSynthetic(geometry::Mount::kEyeToHand, 30, 7);
  std::cout << "synthetic eye-to-hand: base_T_camera error " << run.camera_error_mm << " mm, "
            << run.camera_error_deg << " deg\n";
  EXPECT_LT(run.camera_error_mm, 1.0);
  EXPECT_LT(run.camera_error_deg, 0.05);
  ASSERT_TRUE(run.verify.IsMap());
  EXPECT_EQ(run.verify["count"].as<int>(), 8);
  EXPECT_EQ(run.verify["samples"].size(), 8u);
  for (const char* group : {"max_abs", "rms"}) {
    for (const char* k : {"x", "y", "z", "roll", "pitch", "yaw", "position_mm", "rotation_deg"}) {
      EXPECT_TRUE(run.verify[group][k].IsScalar()) << group << "." << k;
    }
  }
  const double rms_mm = run.verify["rms"]["position_mm"].as<double>();
  const double max_mm = run.verify["max_abs"]["position_mm"].as<double>();
  const double max_deg = run.verify["max_abs"]["rotation_deg"].as<double>();
  std::cout << "synthetic eye-to-hand verify: position RMS " << rms_mm << " mm, max " << max_mm
            << " mm, rotation max " << max_deg << " deg\n";
  EXPECT_LT(max_mm, 1.0);
  EXPECT_LT(max_deg, 0.1);
}

TEST(EndToEnd, SyntheticEyeInHandReachesSubMillimetre) {
  const SynthRun run = calibrateSynthetic(geometry::Mount::kEyeInHand, 24, 11);
  std::cout << "synthetic eye-in-hand: flange_T_camera error " << run.camera_error_mm << " mm, "
            << run.camera_error_deg << " deg\n";
  EXPECT_LT(run.camera_error_mm, 1.0);
  EXPECT_LT(run.camera_error_deg, 0.1);
  ASSERT_TRUE(run.verify.IsMap());
  const double max_mm = run.verify["max_abs"]["position_mm"].as<double>();
  std::cout << "synthetic eye-in-hand verify: position max " << max_mm << " mm\n";
  EXPECT_LT(max_mm, 1.0);
}

struct VispCase {
  const char* folder;
  const char* camera_key;
  std::array<double, 3> published_t_m;
  std::array<double, 3> published_thetau;
};

void runVisp(const VispCase& c, const std::vector<std::string>& import_options) {
  TempDir dir;
  const std::string src = std::string(PICKCELL_DATA_DIR "/visp/") + c.folder;
  const std::string set = (dir / "set").string();
  std::vector<std::string> args = {"import-visp", src, set};
  args.insert(args.end(), import_options.begin(), import_options.end());
  const RunResult imp = runPickcell(args);
  ASSERT_EQ(imp.exit_code, 0) << imp.err;
  const YAML::Node dataset = YAML::LoadFile(set + "/dataset.yaml");
  EXPECT_EQ(dataset["pose_format"].as<std::string>(), "xyz_m_thetau");

  const RunResult cal = runPickcell({"calibrate", set, "--json"});
  ASSERT_EQ(cal.exit_code, 0) << cal.err;
  const YAML::Node doc = YAML::Load(cal.out);
  EXPECT_EQ(doc["counts"]["detected"].as<int>(), 8);
  const Transform ours = matrixOf(doc[c.camera_key]);
  const Transform published = geometry::fromValues(
      geometry::PoseConvention::kXyzMThetau,
      std::vector<double>{c.published_t_m[0], c.published_t_m[1], c.published_t_m[2],
                          c.published_thetau[0], c.published_thetau[1], c.published_thetau[2]});
  const double dt = geometry::translationDistance(ours, published);
  const double dr = geometry::rotationAngleDeg(ours, published);
  const auto t = ours.translation();
  std::cout << c.folder << ": " << c.camera_key << " t = [" << t.x() << ", " << t.y() << ", "
            << t.z() << "] mm, rms " << doc["rms_px"].as<double>() << " px, used "
            << doc["counts"]["used"].as<int>() << "/8; vs ViSP's published " << dt << " mm, " << dr
            << " deg\n";
  // ViSP's run used slightly different intrinsics: close, not equal.
  EXPECT_LT(dt, 10.0);
  EXPECT_LT(dr, 1.5);

  const RunResult loo = runPickcell({"verify", set, "--leave-one-out", "--json"});
  ASSERT_EQ(loo.exit_code, 0) << loo.err;
  const YAML::Node v = YAML::Load(loo.out);
  EXPECT_EQ(v["mode"].as<std::string>(), "leave_one_out");
  EXPECT_EQ(v["count"].as<int>(), 8);
  std::cout << c.folder << " leave-one-out: position RMS " << v["rms"]["position_mm"].as<double>()
            << " mm (max " << v["max_abs"]["position_mm"].as<double>() << "), rotation RMS "
            << v["rms"]["rotation_deg"].as<double>() << " deg (max "
            << v["max_abs"]["rotation_deg"].as<double>() << ")\n";
  // Real data with ~2-5 mm robot/camera residuals (ViSP reports 2.35 / 5.41 mm mean).
  EXPECT_LT(v["rms"]["position_mm"].as<double>(), 15.0);
  EXPECT_LT(v["rms"]["rotation_deg"].as<double>(), 3.0);
}

TEST(EndToEnd, VispEyeToHand) {
  runVisp(
      {"data-eye-to-hand", "base_T_camera", {0.9540, -0.0512, 0.4762}, {-1.1041, -1.1127, 1.2895}},
      {});
}

TEST(EndToEnd, VispEyeInHandWithImagesReferencedInPlace) {
  runVisp({"data-eye-in-hand",
           "flange_T_camera",
           {0.05772, -0.03392, -0.04228},
           {0.001784, 0.009174, 1.581782}},
          {"--no-copy"});
}

}  // namespace
}  // namespace pickcell::testing
