// A ChArUco board on the flange of the rendered synthetic cell, a third of its images cut down
// to partial views: the written dataset must load, detect and calibrate base_T_camera to within
// its uncertainty; the default circle grid on the same kind of cell is solved alongside (both
// printed).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "geometry/transform.hpp"
#include "sim/synth_cell.hpp"
#include "support/temp_dir.hpp"
#include "vision/target.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

// 12 x 8 squares of 20 mm (240 x 160 mm, as large as the default circle grid), 15 mm markers.
vision::TargetSpec charucoBoard() {
  vision::TargetSpec t;
  t.type = vision::TargetType::kCharuco;
  t.cols = 11;
  t.rows = 7;
  t.spacing_mm = 20;
  t.marker_mm = 15;
  t.dictionary = "DICT_5X5_100";
  return t;
}

// The pipeline test's cell (eye-to-hand, 1280 x 800, robot noise, 3 gross outliers).
sim::SyntheticCell writeCell(const fs::path& out, const vision::TargetSpec& target) {
  sim::SceneConfig config;
  config.calibration_samples = 40;
  config.validation_samples = 8;
  config.outliers = 3;
  config.seed = 5;
  config.target = target;
  sim::setImageSize(config, 1280, 800);
  const sim::SyntheticCell cell = sim::generateCell(config);
  sim::writeDataset(cell, out);
  return cell;
}

// Every third calibration image loses the part of the board beyond its centre (alternately
// right and left) to the background: the rest of the board is a partial view.
int cutToPartialViews(const sim::SyntheticCell& cell, const fs::path& dir) {
  int cut = 0;
  for (std::size_t i = 1; i < cell.calibration.size(); i += 3) {
    const sim::SyntheticSample& s = cell.calibration[i];
    std::vector<double> us;
    for (const auto& p : cell.trueImagePoints(s)) us.push_back(p.x());
    std::nth_element(us.begin(), us.begin() + static_cast<long>(us.size() / 2), us.end());
    const int split = static_cast<int>(us[us.size() / 2]);
    const fs::path path = dir / s.image;
    cv::Mat image = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
    const bool right = (i / 3) % 2 == 0;
    const cv::Rect hidden = right ? cv::Rect(split, 0, image.cols - split, image.rows)
                                  : cv::Rect(0, 0, split, image.rows);
    image(hidden).setTo(cell.config.render.background);
    cv::imwrite(path.string(), image);
    ++cut;
  }
  return cut;
}

struct Outcome {
  DatasetSolve solve;
  double camera_mm = 0;
  double camera_deg = 0;
  double target_mm = 0;
};

Outcome solveCell(const fs::path& dir, const sim::SyntheticCell& cell, const char* name) {
  const Dataset dataset = loadDataset(dir);
  Outcome o;
  o.solve = solveDataset(dataset, defaultIntrinsicsMode(dataset), 0);
  const Result& r = o.solve.result;
  o.camera_mm = geometry::translationDistance(r.robot_T_camera, cell.robot_T_camera);
  o.camera_deg = geometry::rotationAngleDeg(r.robot_T_camera, cell.robot_T_camera);
  o.target_mm = geometry::translationDistance(r.robot_T_target, cell.robot_T_target);
  std::printf(
      "[ report ] %s: base_T_camera error %.4f mm %.5f deg (1 sigma %.4f mm), "
      "flange_T_target %.4f mm, rms %.4f px, %d of 40 detected, %d used\n",
      name, o.camera_mm, o.camera_deg, r.camera_sigma_mm, o.target_mm, r.rms_px,
      o.solve.record.detected, r.samples_used);
  return o;
}

TEST(CharucoCalibration, PartialViewsCalibrateWithinTheirUncertainty) {
  const TempDir charuco_dir("pickcell-charuco-cell");
  const sim::SyntheticCell charuco = writeCell(charuco_dir.path(), charucoBoard());
  const fs::path set = charuco_dir.path() / "calibration";
  // The written target.yaml is the board.
  const vision::TargetSpec loaded = vision::loadTargetFile((set / "target.yaml").string());
  EXPECT_EQ(loaded.type, vision::TargetType::kCharuco);
  EXPECT_EQ(loaded.pointCount(), 77);
  EXPECT_EQ(loaded.dictionary, "DICT_5X5_100");
  const int cut = cutToPartialViews(charuco, set);

  const Outcome c = solveCell(set, charuco, "charuco 12 x 8, 1/3 partial views");
  ASSERT_EQ(c.solve.result.status, Status::kSuccess) << c.solve.result.message;
  EXPECT_EQ(c.solve.record.detected, 40);
  // The cut images came back with about half the corners, the others with nearly all.
  int partial = 0;
  for (const Sample& s : c.solve.samples) partial += s.image_points.size() < 50 ? 1 : 0;
  EXPECT_EQ(partial, cut);

  const TempDir circles_dir("pickcell-circles-cell");
  const sim::SyntheticCell circles = writeCell(circles_dir.path(), sim::defaultTarget());
  const Outcome g = solveCell(circles_dir.path() / "calibration", circles,
                              "circles_asymmetric 9 x 7 (default), full views");
  ASSERT_EQ(g.solve.result.status, Status::kSuccess) << g.solve.result.message;

  // ChArUco corners are noisier than refined circle centres (measured: rms 0.07 px against
  // 0.01 px here: the corner window must stay inside the gap to the markers, 7 px at this scale),
  // so the camera is about twice as uncertain; it must still be within 3 of its own sigma and
  // within 0.6 mm / 0.05 deg, 1 m away.
  EXPECT_LT(c.camera_mm, 3 * c.solve.result.camera_sigma_mm);
  EXPECT_LT(c.camera_mm, 0.6);
  EXPECT_LT(c.camera_deg, 0.05);
  EXPECT_LT(c.target_mm, 0.1);
  EXPECT_LT(c.solve.result.rms_px, 0.15);
}

}  // namespace
}  // namespace pickcell::calibration
