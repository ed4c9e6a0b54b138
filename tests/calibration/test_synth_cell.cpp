// The synthetic cell is the truth every calibration test and benchmark compares against, so its
// own promises are checked here: geometry in view, noise as configured, outliers where truth.yaml
// says, files that round-trip.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <yaml-cpp/yaml.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geometry/pose_convention.hpp"
#include "geometry/transform.hpp"
#include "sim/synth_cell.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::sim {
namespace {

namespace fs = std::filesystem;
using geometry::Transform;

double maxAbsDifference(const Transform& a, const Transform& b) {
  return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff();
}

// Rotation of `recorded` relative to `truth` about the flange axes, degrees.
Eigen::Vector3d flangeRotationDeg(const Transform& truth, const Transform& recorded) {
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(truth.linear().transpose() * recorded.linear()));
  return aa.axis() * geometry::radToDeg(aa.angle());
}

TEST(SynthCell, DefaultsMatchTheTargetScenario) {
  const SceneConfig config;
  EXPECT_EQ(config.calibration_samples, 168);
  EXPECT_EQ(config.validation_samples, 20);
  EXPECT_EQ(config.outliers, 3);
  EXPECT_EQ(config.true_camera.width, 1920);
  EXPECT_EQ(config.true_camera.height, 1200);
  EXPECT_FALSE(config.nominal_camera.calibrated);
  EXPECT_EQ(config.nominal_camera.fx, config.nominal_camera.fy);
  EXPECT_NE(config.true_camera.fx, config.true_camera.fy);
  EXPECT_EQ(config.target.type, vision::TargetType::kCirclesAsymmetric);
  EXPECT_DOUBLE_EQ(config.robot_noise_mm, 0.1);
  EXPECT_DOUBLE_EQ(config.robot_noise_deg, 0.02);
  EXPECT_DOUBLE_EQ(config.render.noise_sigma, 2.0);
  EXPECT_DOUBLE_EQ(config.render.blur_sigma_px, 0.6);
  // The camera is about 1 m from the work area.
  EXPECT_NEAR(config.base_T_camera.translation().norm(), 1300, 400);
}

TEST(SynthCell, EverySampleKeepsTheWholeBoardInViewAndIsWellSpread) {
  const SyntheticCell cell = generateCell(SceneConfig{});
  const auto& camera = cell.config.true_camera;
  ASSERT_EQ(cell.calibration.size(), 168u);
  ASSERT_EQ(cell.validation.size(), 20u);
  double depth_min = 1e9;
  double depth_max = 0;
  double widest_rotation = 0;
  const auto rect = sim::boardRectangle(cell.config.target, cell.config.render);
  for (const auto* set : {&cell.calibration, &cell.validation}) {
    for (const auto& s : *set) {
      for (const auto& p : cell.trueImagePoints(s)) {
        EXPECT_GE(p.x(), cell.config.image_margin_px);
        EXPECT_GE(p.y(), cell.config.image_margin_px);
        EXPECT_LE(p.x(), camera.width - 1 - cell.config.image_margin_px);
        EXPECT_LE(p.y(), camera.height - 1 - cell.config.image_margin_px);
      }
      for (double x : {rect.x_min, rect.x_max}) {
        for (double y : {rect.y_min, rect.y_max}) {
          const Eigen::Vector2d q =
              vision::project(camera, s.camera_T_target * Eigen::Vector3d(x, y, 0));
          EXPECT_TRUE(q.x() >= 0 && q.y() >= 0 && q.x() <= camera.width - 1 &&
                      q.y() <= camera.height - 1);
        }
      }
      // The chain of the mount holds exactly for the true poses.
      const Transform chained =
          cell.robot_T_camera.inverse() * s.base_T_flange_true * cell.robot_T_target;
      EXPECT_LT(maxAbsDifference(chained, s.camera_T_target), 1e-9);
      const double depth = s.camera_T_target.translation().z();
      depth_min = std::min(depth_min, depth);
      depth_max = std::max(depth_max, depth);
      widest_rotation = std::max(
          widest_rotation, geometry::rotationAngleDeg(s.base_T_flange_true,
                                                      cell.calibration.front().base_T_flange_true));
    }
  }
  // Depth spread and rotations of a well-conditioned hand-eye set.
  EXPECT_GT(depth_max - depth_min, 200);
  EXPECT_GT(widest_rotation, 40);
}

TEST(SynthCell, RobotNoiseAndOutliersAreAsConfigured) {
  const SceneConfig config;
  const SyntheticCell cell = generateCell(config);
  ASSERT_EQ(cell.outlier_indices.size(), 3u);
  std::vector<double> translation;
  std::vector<double> rotation;
  for (std::size_t i = 0; i < cell.calibration.size(); ++i) {
    const auto& s = cell.calibration[i];
    const bool listed = std::binary_search(cell.outlier_indices.begin(), cell.outlier_indices.end(),
                                           static_cast<int>(i));
    EXPECT_EQ(s.outlier, listed) << i;
    const Eigen::Vector3d dt =
        s.base_T_flange_recorded.translation() - s.base_T_flange_true.translation();
    const Eigen::Vector3d dr = flangeRotationDeg(s.base_T_flange_true, s.base_T_flange_recorded);
    if (listed) {
      // 8 mm and 2 deg, plus a little robot noise.
      EXPECT_NEAR(dt.norm(), config.outlier_mm, 0.6) << i;
      EXPECT_NEAR(dr.norm(), config.outlier_deg, 0.12) << i;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      translation.push_back(dt[k]);
      rotation.push_back(dr[k]);
    }
  }
  auto rms = [](const std::vector<double>& v) {
    double sum = 0;
    for (double x : v) sum += x * x;
    return std::sqrt(sum / static_cast<double>(v.size()));
  };
  auto mean = [](const std::vector<double>& v) {
    double sum = 0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  };
  // 495 values each: the sample sigma is within ~3 % (1 sigma) of the configured one.
  EXPECT_NEAR(rms(translation), config.robot_noise_mm, 0.12 * config.robot_noise_mm);
  EXPECT_NEAR(rms(rotation), config.robot_noise_deg, 0.12 * config.robot_noise_deg);
  EXPECT_NEAR(mean(translation), 0.0, 0.2 * config.robot_noise_mm);
  EXPECT_NEAR(mean(rotation), 0.0, 0.2 * config.robot_noise_deg);
  // The validation poses are exact.
  for (const auto& s : cell.validation) {
    EXPECT_EQ(maxAbsDifference(s.base_T_flange_recorded, s.base_T_flange_true), 0.0);
    EXPECT_FALSE(s.outlier);
  }
}

TEST(SynthCell, SameSeedSameCellOtherSeedOtherCell) {
  SceneConfig config;
  config.calibration_samples = 12;
  config.validation_samples = 3;
  const SyntheticCell a = generateCell(config);
  const SyntheticCell b = generateCell(config);
  config.seed = 2;
  const SyntheticCell c = generateCell(config);
  for (std::size_t i = 0; i < a.calibration.size(); ++i) {
    EXPECT_EQ(maxAbsDifference(a.calibration[i].base_T_flange_recorded,
                               b.calibration[i].base_T_flange_recorded),
              0.0);
    EXPECT_EQ(a.calibration[i].render_seed, b.calibration[i].render_seed);
  }
  EXPECT_EQ(a.outlier_indices, b.outlier_indices);
  EXPECT_GT(
      maxAbsDifference(a.calibration[0].base_T_flange_true, c.calibration[0].base_T_flange_true),
      1.0);
}

TEST(SynthCell, EyeInHandChainsThroughTheFlangeCamera) {
  SceneConfig config;
  config.mount = geometry::Mount::kEyeInHand;
  config.calibration_samples = 10;
  config.validation_samples = 2;
  const SyntheticCell cell = generateCell(config);
  EXPECT_LT(maxAbsDifference(cell.robot_T_camera, config.flange_T_camera), 1e-12);
  for (const auto& s : cell.calibration) {
    const Transform chained =
        config.flange_T_camera.inverse() * s.base_T_flange_true.inverse() * config.base_T_target;
    EXPECT_LT(maxAbsDifference(chained, s.camera_T_target), 1e-9);
  }
  EXPECT_NE(truthYaml(cell).find("flange_T_camera:"), std::string::npos);
}

TEST(SynthCell, RenderedDefaultImageShowsTheGridWhereTheTruthSaysIt) {
  SceneConfig config;
  config.calibration_samples = 2;
  config.validation_samples = 0;
  config.outliers = 0;
  const SyntheticCell cell = generateCell(config);
  const CellRenderer renderer(cell);
  const cv::Mat image = renderer.render(cell.calibration[0]);
  ASSERT_EQ(image.cols, 1920);
  ASSERT_EQ(image.rows, 1200);
  EXPECT_EQ(cv::norm(image, renderer.render(cell.calibration[0]), cv::NORM_INF), 0.0);
  std::vector<cv::Point2f> centres;
  ASSERT_TRUE(cv::findCirclesGrid(image, cv::Size(config.target.cols, config.target.rows), centres,
                                  cv::CALIB_CB_ASYMMETRIC_GRID));
  const auto truth = cell.trueImagePoints(cell.calibration[0]);
  ASSERT_EQ(centres.size(), truth.size());
  // OpenCV may number the grid from either end; take the order that fits.
  double forward = 0;
  double backward = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const auto& c = centres[i];
    forward = std::max(forward, (Eigen::Vector2d(c.x, c.y) - truth[i]).norm());
    backward = std::max(backward, (Eigen::Vector2d(c.x, c.y) - truth[truth.size() - 1 - i]).norm());
  }
  // The blob detector's own centres are good to a few tenths of a pixel.
  EXPECT_LT(std::min(forward, backward), 0.5);
}

std::vector<std::vector<std::string>> readCsv(const fs::path& path) {
  std::ifstream file(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(file, line)) {
    std::vector<std::string> fields;
    std::stringstream stream(line);
    std::string field;
    while (std::getline(stream, field, ',')) fields.push_back(field);
    rows.push_back(fields);
  }
  return rows;
}

TEST(SynthCell, WrittenDatasetRoundTrips) {
  SceneConfig config;
  config.calibration_samples = 5;
  config.validation_samples = 2;
  config.outliers = 1;
  setImageSize(config, 640, 400);
  const SyntheticCell cell = generateCell(config);
  const fs::path out =
      fs::path(testing::TempDir()) / ("pickcell_synth_" + std::to_string(::getpid()));
  fs::remove_all(out);
  writeDataset(cell, out);
  const CellRenderer renderer(cell);

  for (const char* name : {"calibration", "validation"}) {
    const fs::path dir = out / name;
    const auto& samples = std::string(name) == "calibration" ? cell.calibration : cell.validation;
    for (const char* file :
         {"target.yaml", "camera.yaml", "dataset.yaml", "poses.csv", "truth.yaml"}) {
      EXPECT_TRUE(fs::exists(dir / file)) << dir / file;
    }
    const YAML::Node camera = YAML::LoadFile((dir / "camera.yaml").string());
    EXPECT_EQ(camera["width"].as<int>(), 640);
    EXPECT_FALSE(camera["calibrated"].as<bool>());
    EXPECT_DOUBLE_EQ(camera["fx"].as<double>(), cell.config.nominal_camera.fx);
    EXPECT_EQ(camera["distortion"].size(), 5u);
    const YAML::Node target = YAML::LoadFile((dir / "target.yaml").string());
    EXPECT_EQ(target["type"].as<std::string>(), "circles_asymmetric");
    EXPECT_EQ(target["rows"].as<int>(), 9);
    EXPECT_EQ(YAML::LoadFile((dir / "dataset.yaml").string())["mount"].as<std::string>(),
              "eye_to_hand");

    const auto rows = readCsv(dir / "poses.csv");
    ASSERT_EQ(rows.size(), samples.size() + 1);
    EXPECT_EQ(rows[0], (std::vector<std::string>{"image", "x", "y", "z", "roll", "pitch", "yaw"}));
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const auto& r = rows[i + 1];
      ASSERT_EQ(r.size(), 7u);
      EXPECT_EQ(r[0], samples[i].image);
      geometry::XyzRpy pose;
      pose.x_mm = std::stod(r[1]);
      pose.y_mm = std::stod(r[2]);
      pose.z_mm = std::stod(r[3]);
      pose.roll_deg = std::stod(r[4]);
      pose.pitch_deg = std::stod(r[5]);
      pose.yaw_deg = std::stod(r[6]);
      const Transform read = geometry::fromXyzMmRpyDeg(pose);
      EXPECT_LT(geometry::translationDistance(read, samples[i].base_T_flange_recorded), 1e-8);
      EXPECT_LT(geometry::rotationAngleDeg(read, samples[i].base_T_flange_recorded), 1e-7);
      const cv::Mat image = cv::imread((dir / r[0]).string(), cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(image.empty()) << dir / r[0];
      EXPECT_EQ(image.type(), CV_8UC1);
      EXPECT_EQ(image.cols, 640);
      EXPECT_EQ(cv::norm(image, renderer.render(samples[i]), cv::NORM_INF), 0.0);
    }
  }
  // No temporary files are left behind.
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
  }

  const YAML::Node truth = YAML::LoadFile((out / "truth.yaml").string());
  std::vector<double> m;
  for (const auto& v : truth["base_T_camera"]["matrix"]) m.push_back(v.as<double>());
  ASSERT_EQ(m.size(), 16u);
  EXPECT_LT(maxAbsDifference(geometry::fromValues(geometry::PoseConvention::kMatrix, m),
                             cell.robot_T_camera),
            1e-9);
  m.clear();
  for (const auto& v : truth["flange_T_target"]["matrix"]) m.push_back(v.as<double>());
  EXPECT_LT(maxAbsDifference(geometry::fromValues(geometry::PoseConvention::kMatrix, m),
                             cell.robot_T_target),
            1e-9);
  EXPECT_DOUBLE_EQ(truth["camera"]["fx"].as<double>(), cell.config.true_camera.fx);
  EXPECT_DOUBLE_EQ(truth["camera"]["distortion"][0].as<double>(),
                   cell.config.true_camera.distortion[0]);
  ASSERT_EQ(truth["outliers"]["indices"].size(), 1u);
  EXPECT_EQ(truth["outliers"]["indices"][0].as<int>(), cell.outlier_indices[0]);
  EXPECT_EQ(truth["outliers"]["images"][0].as<std::string>(),
            cell.calibration[static_cast<std::size_t>(cell.outlier_indices[0])].image);
  EXPECT_DOUBLE_EQ(truth["robot_noise"]["sigma_mm"].as<double>(), 0.1);
  fs::remove_all(out);
}

TEST(SynthCell, ImpossibleConfigsAreRejectedWithAReason) {
  SceneConfig config;
  config.outliers = config.calibration_samples + 1;
  EXPECT_THROW(generateCell(config), std::invalid_argument);
  config = SceneConfig{};
  config.working_distance_mm = 200;  // the board cannot fit the image this close
  config.depth_spread_mm = 10;
  config.calibration_samples = 1;
  config.outliers = 0;
  try {
    generateCell(config);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("inside the image"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pickcell::sim
