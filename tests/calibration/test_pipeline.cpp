// solveDataset(), the dataset -> detection -> solve -> record pipeline the daemon shares with
// `pickcell calibrate`, on rendered synthetic cells with known truth: the same record as the real
// binary, the truth within a tenth of a millimetre, a verdict, and the two ways it can stop
// (bad input throws, too few detections is a status).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "calibration/verdict.hpp"
#include "calibration/verify.hpp"
#include "io/errors.hpp"
#include "sim/synth_cell.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"
#include "vision/pnp.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

// A rendered eye-to-hand cell with the synthetic cell's default noise (0.1 mm / 0.02 deg robot
// noise, 3 gross outliers of 8 mm / 2 deg, image noise and blur) at 1280 x 800.
sim::SyntheticCell renderCell(const fs::path& out, int samples, int outliers) {
  sim::SceneConfig config;
  config.calibration_samples = samples;
  config.validation_samples = 8;
  config.outliers = outliers;
  config.seed = 5;
  sim::setImageSize(config, 1280, 800);
  const sim::SyntheticCell cell = sim::generateCell(config);
  sim::writeDataset(cell, out);
  return cell;
}

// One rendered dataset for the suite: rendering is the slow part.
class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("pickcell-pipeline");
    cell_ = new sim::SyntheticCell(renderCell(dir_->path(), 40, 3));
  }
  static void TearDownTestSuite() {
    delete cell_;
    delete dir_;
  }
  static fs::path set() { return dir_->path() / "calibration"; }

  static TempDir* dir_;
  static sim::SyntheticCell* cell_;
};
TempDir* PipelineTest::dir_ = nullptr;
sim::SyntheticCell* PipelineTest::cell_ = nullptr;

// The largest position error of the flange poses the calibration predicts from the validation
// images (recorded there with the true poses): what `pickcell verify` reports.
double validationErrorMm(const fs::path& directory, const CalibrationRecord& record) {
  const Dataset validation = loadDataset(directory);
  const DetectionRun run = detectAll(validation, std::nullopt, "", nullptr, 1);
  const auto points = vision::objectPoints(validation.target);
  double worst = 0;
  int checked = 0;
  for (std::size_t i = 0; i < run.detections.size(); ++i) {
    const vision::PnpResult pnp = vision::estimatePose(record.camera, points, run.detections[i]);
    if (!run.detections[i].found || !pnp.ok) continue;
    const geometry::Transform predicted = predictBaseTFlange(
        record.mount, record.robot_T_camera, record.robot_T_target, pnp.camera_T_target);
    worst = std::max(worst, poseError(validation.entries[i].base_T_flange, predicted).position_mm);
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(validation.entries.size()));
  return worst;
}

TEST_F(PipelineTest, SolvesARenderedCellToTheTruth) {
  const Dataset dataset = loadDataset(set());
  const IntrinsicsMode mode = defaultIntrinsicsMode(dataset);
  EXPECT_EQ(mode, IntrinsicsMode::kRefine);  // camera.yaml holds nominal values
  const DatasetSolve solve = solveDataset(dataset, mode, 0);
  ASSERT_EQ(solve.result.status, Status::kSuccess) << solve.result.message;
  const double camera_mm =
      geometry::translationDistance(solve.result.robot_T_camera, cell_->robot_T_camera);
  const double camera_deg =
      geometry::rotationAngleDeg(solve.result.robot_T_camera, cell_->robot_T_camera);
  const double target_mm =
      geometry::translationDistance(solve.result.robot_T_target, cell_->robot_T_target);
  const double validation_mm = validationErrorMm(dir_->path() / "validation", solve.record);
  std::printf(
      "  40 rendered samples: predicted flange pose max error %.4f mm on 8 validation images; "
      "base_T_camera error %.4f mm %.5f deg (1 sigma %.4f mm), flange_T_target %.4f mm, rms "
      "%.4f px, %d used, %d outliers\n",
      validation_mm, camera_mm, camera_deg, solve.result.camera_sigma_mm, target_mm,
      solve.result.rms_px, solve.result.samples_used, solve.result.outliers);
  EXPECT_LT(validation_mm, 0.1);
  // The camera, 1 m away, is less well determined along its viewing direction: within 3 sigma.
  EXPECT_LT(camera_mm, 3 * solve.result.camera_sigma_mm);
  EXPECT_LT(camera_mm, 0.5);
  EXPECT_LT(camera_deg, 0.03);
  EXPECT_LT(target_mm, 0.1);

  // Everything was detected; the planted outliers are the ones the record names.
  EXPECT_EQ(solve.samples.size(), 40u);
  EXPECT_EQ(solve.index.size(), 40u);
  EXPECT_EQ(solve.options.intrinsics_mode, IntrinsicsMode::kRefine);
  EXPECT_EQ(solve.run.size.width, 1280);
  EXPECT_EQ(solve.run.size.height, 800);
  std::vector<int> outliers;
  for (std::size_t i = 0; i < solve.record.samples.size(); ++i) {
    if (solve.record.samples[i].status == SampleStatus::kOutlier) {
      outliers.push_back(static_cast<int>(i));
    }
  }
  EXPECT_EQ(outliers, cell_->outlier_indices);
  EXPECT_EQ(solve.record.total, 40);
  EXPECT_EQ(solve.record.detected, 40);
  EXPECT_EQ(solve.record.used, 37);

  // The cell is well spread, so the daemon would tell the PLC it is good.
  const Judgement j = judge(solve.result, solve.samples, VerdictLimits{},
                            Eigen::Vector3d(-400, -1200, -100), Eigen::Vector3d(400, -600, 300));
  std::printf("  verdict %s: %s\n", std::string(verdictName(j.verdict)).c_str(), j.reason.c_str());
  EXPECT_EQ(j.verdict, Verdict::kOk) << j.reason;
}

void expectNear(double a, double b, const std::string& what) {
  EXPECT_NEAR(a, b, 1e-9 * std::max(1.0, std::abs(b))) << what;
}

// The same record up to rounding (Ceres' threads do not add in a fixed order).
void expectSameRecord(const CalibrationRecord& a, const CalibrationRecord& b) {
  EXPECT_LT((a.robot_T_camera.matrix() - b.robot_T_camera.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((a.robot_T_target.matrix() - b.robot_T_target.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  for (const auto& [x, y, what] :
       {std::tuple{a.camera.fx, b.camera.fx, "fx"}, std::tuple{a.camera.fy, b.camera.fy, "fy"},
        std::tuple{a.camera.cx, b.camera.cx, "cx"}, std::tuple{a.camera.cy, b.camera.cy, "cy"},
        std::tuple{a.camera.distortion[0], b.camera.distortion[0], "k1"},
        std::tuple{a.rms_px, b.rms_px, "rms_px"},
        std::tuple{a.robot_sigma_mm, b.robot_sigma_mm, "robot mm"},
        std::tuple{a.camera_sigma_mm, b.camera_sigma_mm, "camera mm"}}) {
    expectNear(x, y, what);
  }
  EXPECT_EQ(a.mount, b.mount);
  EXPECT_EQ(a.intrinsics_mode, b.intrinsics_mode);
  EXPECT_EQ(a.camera.calibrated, b.camera.calibrated);
  EXPECT_EQ(std::tie(a.total, a.detected, a.used, a.outliers, a.iterations),
            std::tie(b.total, b.detected, b.used, b.outliers, b.iterations));
  EXPECT_EQ(a.dataset, b.dataset);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    EXPECT_EQ(a.samples[i].image, b.samples[i].image);
    EXPECT_EQ(a.samples[i].status, b.samples[i].status) << a.samples[i].image;
    EXPECT_EQ(a.samples[i].reason, b.samples[i].reason) << a.samples[i].image;
    expectNear(a.samples[i].error_sigma, b.samples[i].error_sigma, a.samples[i].image);
    expectNear(a.samples[i].rms_px, b.samples[i].rms_px, a.samples[i].image);
  }
}

TEST_F(PipelineTest, RecordIsTheOnePickcellCalibrateWrites) {
  if (!fs::exists(PICKCELL_BINARY)) GTEST_SKIP() << "build the pickcell target first";
  const fs::path written = dir_->path() / "cli.yaml";
  const auto run = testing::runPickcell({"calibrate", set().string(), "--out", written.string()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const CalibrationRecord cli = readCalibrationFile(written);

  const Dataset dataset = loadDataset(set());
  const DatasetSolve solve = solveDataset(dataset, defaultIntrinsicsMode(dataset), 0);
  ASSERT_EQ(solve.result.status, Status::kSuccess);
  expectSameRecord(solve.record, cli);
}

TEST_F(PipelineTest, OneThreadGivesTheSameCalibration) {
  const Dataset dataset = loadDataset(set());
  const DatasetSolve all = solveDataset(dataset, IntrinsicsMode::kRefine, 0);
  const DatasetSolve one = solveDataset(dataset, IntrinsicsMode::kRefine, 1);
  EXPECT_EQ(one.options.threads, 1);
  ASSERT_EQ(one.result.status, Status::kSuccess);
  const double difference_mm =
      geometry::translationDistance(all.result.robot_T_camera, one.result.robot_T_camera);
  std::printf("  1 thread vs all cores: base_T_camera differs by %.3g mm, %.3f s vs %.3f s\n",
              difference_mm, one.result.solve_seconds, all.result.solve_seconds);
  EXPECT_LT(difference_mm, 1e-6);
  EXPECT_EQ(one.record.outliers, all.record.outliers);
  for (std::size_t i = 0; i < all.run.detections.size(); ++i) {
    EXPECT_EQ(one.run.detections[i].image_points, all.run.detections[i].image_points) << i;
  }
}

TEST_F(PipelineTest, FixedIntrinsicsAndDatasetNoiseReachTheOptions) {
  Dataset dataset = loadDataset(set());
  dataset.camera->calibrated = true;
  EXPECT_EQ(defaultIntrinsicsMode(dataset), IntrinsicsMode::kFixed);
  dataset.robot_sigma_mm = 0.2;
  const Options options = solverOptions(dataset, IntrinsicsMode::kFixed, {1280, 800});
  EXPECT_EQ(options.intrinsics_mode, IntrinsicsMode::kFixed);
  EXPECT_EQ(options.initial_intrinsics.fx, dataset.camera->fx);
  EXPECT_DOUBLE_EQ(options.robot_sigma_mm, 0.2);
  EXPECT_FALSE(options.estimate_robot_sigma);  // the user's number is used as given

  dataset.camera.reset();
  EXPECT_EQ(defaultIntrinsicsMode(dataset), IntrinsicsMode::kEstimate);
  const Options estimate = solverOptions(dataset, IntrinsicsMode::kEstimate, {1280, 800});
  EXPECT_EQ(estimate.initial_intrinsics.width, 1280);
  EXPECT_EQ(estimate.initial_intrinsics.height, 800);
}

// A small dataset of its own for the tests that damage it.
class DamagedDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override { cell_ = renderCell(dir_.path(), 5, 0); }
  fs::path set() const { return dir_.path() / "calibration"; }
  fs::path image(int i) const {
    return set() / cell_.calibration[static_cast<std::size_t>(i)].image;
  }
  void blank(int i) const {
    cv::imwrite(image(i).string(), cv::Mat(800, 1280, CV_8UC1, cv::Scalar(128)));
  }

  TempDir dir_{"pickcell-pipeline-damaged"};
  sim::SyntheticCell cell_;
};

TEST_F(DamagedDatasetTest, TooFewDetectedImagesIsAStatusNotAThrow) {
  for (int i : {0, 2, 3}) blank(i);
  const Dataset dataset = loadDataset(set());
  DatasetSolve solve;
  ASSERT_NO_THROW(solve = solveDataset(dataset, IntrinsicsMode::kRefine, 1));
  EXPECT_EQ(solve.result.status, Status::kTooFewSamples);
  EXPECT_NE(solve.result.message.find("only 2 of 5 images show the target"), std::string::npos)
      << solve.result.message;
  EXPECT_EQ(solve.index, (std::vector<int>{1, 4}));
  EXPECT_EQ(solve.result.iterations, 0);  // the solver was not called
  ASSERT_EQ(solve.record.samples.size(), 5u);
  EXPECT_EQ(solve.record.samples[0].status, SampleStatus::kRejected);
  EXPECT_FALSE(solve.record.samples[0].reason.empty());
  EXPECT_EQ(solve.record.detected, 2);
  const Judgement j = judge(solve.result, solve.samples, VerdictLimits{}, Eigen::Vector3d::Zero(),
                            Eigen::Vector3d::Zero());
  EXPECT_EQ(j.verdict, Verdict::kTooFewSamples) << j.reason;
}

TEST_F(DamagedDatasetTest, UnreadableImageIsAnInputErrorNamingTheLine) {
  fs::remove(image(3));
  const Dataset dataset = loadDataset(set());
  try {
    solveDataset(dataset, IntrinsicsMode::kRefine, 1);
    ADD_FAILURE() << "expected pickcell::InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 5) << e.what();  // header, then images 0..3
    EXPECT_NE(std::string(e.what()).find("cannot read image"), std::string::npos) << e.what();
  }
}

TEST_F(DamagedDatasetTest, ImageOfAnotherSizeIsAnInputError) {
  cv::imwrite(image(1).string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  const Dataset dataset = loadDataset(set());
  try {
    solveDataset(dataset, IntrinsicsMode::kRefine, 0);
    ADD_FAILURE() << "expected pickcell::InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is 640x480, expected 1280x800 (camera.yaml)"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace pickcell::calibration
