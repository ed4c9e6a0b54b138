// pickcell detect through the real binary: on a rendered set with the true lens in camera.yaml,
// the exported points and camera_T_target against the renderer's truth; on ViSP's real
// AprilTag set, every view posed; without camera.yaml, the points only, said so.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geometry/transform.hpp"
#include "sim/synth_cell.hpp"
#include "support/run_pickcell.hpp"
#include "vision/target.hpp"

namespace pickcell::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string cameraYamlText(const vision::CameraIntrinsics& c) {
  std::ostringstream s;
  s << std::setprecision(17) << "width: " << c.width << "\nheight: " << c.height
    << "\nfx: " << c.fx << "\nfy: " << c.fy << "\ncx: " << c.cx << "\ncy: " << c.cy
    << "\ndistortion: [" << c.distortion[0] << ", " << c.distortion[1] << ", " << c.distortion[2]
    << ", " << c.distortion[3] << ", " << c.distortion[4] << "]\ncalibrated: true\n";
  return s.str();
}

geometry::Transform transformOf(const json& rows) {
  geometry::Transform t = geometry::Transform::Identity();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) t.matrix()(r, c) = rows.at(r).at(c).get<double>();
  }
  return t;
}

TEST(Detect, ExportsTruePointsAndPoses) {
  TempDir dir;
  sim::SceneConfig config;
  config.calibration_samples = 6;
  config.validation_samples = 0;
  config.outliers = 0;
  config.seed = 21;
  sim::setImageSize(config, 640, 480);
  const sim::SyntheticCell cell = sim::generateCell(config);
  sim::writeDataset(cell, dir.path());
  const fs::path set = dir / "calibration";
  std::ofstream(set / "camera.yaml") << cameraYamlText(cell.config.true_camera);

  const RunResult r = runPickcell({"detect", set.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json doc = json::parse(r.out);
  EXPECT_EQ(doc["format"], "pickcell-detect-1");
  EXPECT_EQ(doc["intrinsics"], "calibrated");
  EXPECT_EQ(r.err.find("nominal"), std::string::npos) << r.err;
  ASSERT_EQ(doc["images"].size(), cell.calibration.size());
  EXPECT_EQ(doc["total"], 6);
  const auto object_points = vision::objectPoints(cell.config.target);
  double worst_px = 0, worst_mm = 0, worst_deg = 0;
  for (std::size_t i = 0; i < cell.calibration.size(); ++i) {
    const json& view = doc["images"][i];
    const sim::SyntheticSample& truth = cell.calibration[i];
    EXPECT_EQ(view["image"], truth.image);
    ASSERT_TRUE(view["found"].get<bool>()) << view["failure"];
    EXPECT_TRUE(view["failure"].is_null());
    const auto true_points = cell.trueImagePoints(truth);
    ASSERT_EQ(view["image_points"].size(), view["object_indices"].size());
    ASSERT_EQ(view["object_points_mm"].size(), view["object_indices"].size());
    for (std::size_t k = 0; k < view["image_points"].size(); ++k) {
      const int index = view["object_indices"][k];
      const Eigen::Vector2d p(view["image_points"][k][0], view["image_points"][k][1]);
      worst_px = std::max(worst_px, (p - true_points[static_cast<std::size_t>(index)]).norm());
      const Eigen::Vector3d q(view["object_points_mm"][k][0], view["object_points_mm"][k][1],
                              view["object_points_mm"][k][2]);
      EXPECT_EQ(q, object_points[static_cast<std::size_t>(index)]);
    }
    const geometry::Transform camera_T_target = transformOf(view["camera_T_target"]);
    worst_mm = std::max(worst_mm,
                        geometry::translationDistance(camera_T_target, truth.camera_T_target));
    worst_deg =
        std::max(worst_deg, geometry::rotationAngleDeg(camera_T_target, truth.camera_T_target));
    EXPECT_LT(view["rms_px"].get<double>(), 0.5);
  }
  std::printf("[ report ] detect vs truth (640 x 480, ~1 m): points within %.3f px, "
              "camera_T_target within %.3f mm, %.4f deg\n",
              worst_px, worst_mm, worst_deg);
  EXPECT_LT(worst_px, 0.15);
  EXPECT_LT(worst_mm, 0.5);
  EXPECT_LT(worst_deg, 0.05);

  // Text: one line per image; the second run reuses the detections file.
  const RunResult text = runPickcell({"detect", set.string()});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.err.find("reused 6 of 6 detections"), std::string::npos) << text.err;
  EXPECT_NE(text.out.find(cell.calibration[0].image + "  found  "), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("PnP RMS "), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("target found in 6 of 6 images"), std::string::npos) << text.out;
}

TEST(Detect, WithoutCameraYamlGivesPointsOnly) {
  TempDir dir;
  const RunResult imp = runPickcell({"import-visp", PICKCELL_DATA_DIR "/visp/data-eye-to-hand",
                                     (dir / "set").string()});
  ASSERT_EQ(imp.exit_code, 0) << imp.err;
  const RunResult posed = runPickcell({"detect", (dir / "set").string()});
  ASSERT_EQ(posed.exit_code, 0) << posed.err;
  EXPECT_NE(posed.out.find("target found in 8 of 8 images"), std::string::npos) << posed.out;

  fs::remove(dir / "set" / "camera.yaml");
  const RunResult r = runPickcell({"detect", (dir / "set").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("no camera.yaml"), std::string::npos) << r.err;
  const json doc = json::parse(r.out);
  EXPECT_TRUE(doc["camera"].is_null());
  EXPECT_TRUE(doc["intrinsics"].is_null());
  for (const json& view : doc["images"]) {
    EXPECT_TRUE(view["found"].get<bool>());
    EXPECT_EQ(view["image_points"].size(), 4u);
    EXPECT_TRUE(view["camera_T_target"].is_null());
    EXPECT_TRUE(view["rms_px"].is_null());
  }
}

TEST(Detect, NominalIntrinsicsAreSaidToGiveApproximatePoses) {
  // pickcell-synth's camera.yaml: the nominal lens, calibrated: false.
  TempDir dir;
  sim::SceneConfig config;
  config.calibration_samples = 2;
  config.validation_samples = 0;
  config.outliers = 0;
  sim::setImageSize(config, 640, 480);
  sim::writeDataset(sim::generateCell(config), dir.path());
  const fs::path set = dir / "calibration";
  const std::string note = "pickcell: note: camera.yaml in " + set.string() +
                           " says calibrated: false: camera_T_target is from these nominal "
                           "intrinsics, so it is approximate";
  const RunResult text = runPickcell({"detect", set.string()});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.err.find(note), std::string::npos) << text.err;
  EXPECT_NE(text.out.find("target found in 2 of 2 images"), std::string::npos) << text.out;
  const RunResult r = runPickcell({"detect", set.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(note), std::string::npos) << r.err;
  const json doc = json::parse(r.out);
  EXPECT_EQ(doc["intrinsics"], "nominal");
  EXPECT_FALSE(doc["images"][0]["camera_T_target"].is_null());
}

TEST(Detect, UsageErrors) {
  const RunResult none = runPickcell({"detect"});
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("missing DATASET"), std::string::npos) << none.err;
  const RunResult help = runPickcell({"detect", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("camera_T_target"), std::string::npos);
  const RunResult main_help = runPickcell({"--help"});
  EXPECT_NE(main_help.out.find("detect DATASET"), std::string::npos);
}

}  // namespace
}  // namespace pickcell::testing
