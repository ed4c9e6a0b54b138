// The calibration verdict on solves of synthetic cells built to fail one way each (too few poses,
// rotations about one axis or too small, one depth, noisy pixels, corrupt robot poses, bad
// options), and the predicted pick error against hand-derived cases and a Monte-Carlo estimate.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "calibration/handeye.hpp"
#include "calibration/verdict.hpp"
#include "geometry/transform.hpp"
#include "support/handeye_scene.hpp"

namespace pickcell::calibration {
namespace {

using geometry::degToRad;
using geometry::Transform;
using testing::fromVectors;
using testing::Scene;
using testing::SceneConfig;

// How the views of a constructed cell spread. Unlike makeScene(), the depth is that of the
// target's origin (what judge() measures), so depth_spread_mm = 0 puts every origin at 1 m.
struct Spread {
  double tilt_deg = 35;  ///< about the camera's x and y axes, uniform +-
  double spin_deg = 30;  ///< about the board normal, uniform +-
  double depth_spread_mm = 150;
};

struct Cell {
  Scene scene;
  std::vector<Transform> true_camera_T_target;
};

// One view: the board roughly centred in the image, its origin at `depth`; false if it does not
// fit the image.
bool addView(const Transform& camera_T_target, std::mt19937& rng, Cell* cell) {
  Scene& scene = cell->scene;
  std::normal_distribution<double> gauss(0.0, 1.0);
  Sample sample;
  for (std::size_t k = 0; k < scene.object_points.size(); ++k) {
    const Eigen::Vector3d p = camera_T_target * scene.object_points[k];
    const Eigen::Vector2d px = vision::project(scene.camera, p);
    if (p.z() < 100 || px.x() < 20 || px.y() < 20 || px.x() > scene.camera.width - 20 ||
        px.y() > scene.camera.height - 20) {
      return false;
    }
    const double noise = scene.config.pixel_noise;
    sample.image_points.push_back(px + noise * Eigen::Vector2d(gauss(rng), gauss(rng)));
    sample.object_indices.push_back(static_cast<int>(k));
  }
  const Transform true_base_T_flange =
      scene.config.mount == Mount::kEyeToHand
          ? scene.robot_T_camera * camera_T_target * scene.robot_T_target.inverse()
          : scene.robot_T_target * camera_T_target.inverse() * scene.robot_T_camera.inverse();
  const Eigen::Vector3d noise_w(gauss(rng), gauss(rng), gauss(rng));
  const Eigen::Vector3d noise_t(gauss(rng), gauss(rng), gauss(rng));
  sample.base_T_flange =
      true_base_T_flange * fromVectors(degToRad(scene.config.robot_noise_deg) * noise_w,
                                       scene.config.robot_noise_mm * noise_t);
  sample.name = "view_" + std::to_string(scene.samples.size());
  scene.true_base_T_flange.push_back(true_base_T_flange);
  scene.samples.push_back(std::move(sample));
  cell->true_camera_T_target.push_back(camera_T_target);
  return true;
}

// makeScene()'s camera, board and truth, with views spread as asked; `outliers` samples get a
// gross pose error of 8 mm and 2 deg.
Cell makeCell(int samples, const Spread& spread, double pixel_noise = 0.07, int outliers = 0,
              Mount mount = Mount::kEyeToHand, unsigned seed = 3) {
  Cell cell;
  cell.scene =
      testing::makeScene({.mount = mount, .samples = 0, .pixel_noise = pixel_noise, .seed = seed});
  cell.scene.config.samples = samples;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::Vector3d board_centre(170, 60, 0);
  while (static_cast<int>(cell.scene.samples.size()) < samples) {
    const Eigen::Matrix3d r = geometry::rotX(degToRad(spread.tilt_deg * unit(rng))) *
                              geometry::rotY(degToRad(spread.tilt_deg * unit(rng))) *
                              geometry::rotZ(degToRad(spread.spin_deg * unit(rng)));
    const double depth = 1000 + spread.depth_spread_mm * unit(rng);
    // The board centre near the optical axis; the origin exactly at `depth`.
    Eigen::Vector3d t = -(r * board_centre);
    t.x() += 0.12 * depth * unit(rng);
    t.y() += 0.08 * depth * unit(rng);
    t.z() = depth;
    addView(geometry::makeTransform(r, t), rng, &cell);
  }
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int k = 0; k < outliers; ++k) {
    const int index = (2 * k + 1) * samples / (2 * outliers);
    auto& sample = cell.scene.samples[static_cast<std::size_t>(index)];
    const Eigen::Vector3d w(gauss(rng), gauss(rng), gauss(rng));
    const Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    sample.base_T_flange =
        sample.base_T_flange * fromVectors(degToRad(2.0) * w.normalized(), 8.0 * d.normalized());
    cell.scene.outliers.push_back(index);
  }
  return cell;
}

// The working volume of the eye-to-hand cell: a table about 1 m below the camera.
const Eigen::Vector3d kBoxMin(350, -420, -50);
const Eigen::Vector3d kBoxMax(950, 180, 250);

struct Judged {
  Result result;
  Judgement judgement;
};

Judged solveAndJudge(const char* label, const Cell& cell, Options options) {
  Judged out;
  out.result = calibrate(cell.scene.object_points, cell.scene.samples, options);
  out.judgement = judge(out.result, cell.scene.samples, VerdictLimits{}, kBoxMin, kBoxMax);
  const Judgement& j = out.judgement;
  const testing::PoseError error = testing::cameraError(out.result, cell.scene);
  std::printf(
      "  [%s] status %s -> %s: %s\n    rms %.3f px, used %d, outliers %d + %d, rotation "
      "spread %.1f deg, depth spread %.3f, sigma %.4f mm %.5f deg, predicted %.4f mm, "
      "camera error %.4f mm %.5f deg, robot sigma %.3f mm\n",
      label, std::string(statusName(out.result.status)).c_str(),
      std::string(verdictName(j.verdict)).c_str(), j.reason.c_str(), j.rms_px, j.used, j.outliers,
      j.unflagged_outliers, j.rotation_spread_deg, j.depth_spread_ratio, j.sigma_mm, j.sigma_deg,
      j.predicted_error_mm, error.mm, error.deg, out.result.robot_sigma_mm);
  return out;
}

Judged solveAndJudge(const char* label, const Cell& cell) {
  return solveAndJudge(label, cell, testing::sceneOptions(cell.scene, IntrinsicsMode::kFixed));
}

// The spreads judge() should find, from the true camera_T_target of the inliers.
struct TrueSpreads {
  double depth_ratio = 0;
  double rotation_deg = 0;
};

TrueSpreads trueSpreads(const Cell& cell, const Result& result) {
  std::vector<const Transform*> inliers;
  for (std::size_t i = 0; i < cell.true_camera_T_target.size(); ++i) {
    if (!result.samples[i].outlier) inliers.push_back(&cell.true_camera_T_target[i]);
  }
  double z_min = 1e9, z_max = -1e9, z_sum = 0;
  TrueSpreads spreads;
  for (const Transform* a : inliers) {
    const double z = a->translation().z();
    z_min = std::min(z_min, z);
    z_max = std::max(z_max, z);
    z_sum += z;
    for (const Transform* b : inliers) {
      spreads.rotation_deg = std::max(spreads.rotation_deg, geometry::rotationAngleDeg(*a, *b));
    }
  }
  spreads.depth_ratio = (z_max - z_min) / (z_sum / static_cast<double>(inliers.size()));
  return spreads;
}

TEST(Verdict, NamesAdviceAndRegisterValues) {
  const std::vector<std::string> expected = {"ok",
                                             "too_few_samples",
                                             "insufficient_rotation",
                                             "insufficient_depth_spread",
                                             "too_many_outliers",
                                             "poor_detection",
                                             "failed"};
  const std::vector<Verdict> all = allVerdicts();
  ASSERT_EQ(all.size(), expected.size());
  std::set<std::string> advice;
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(static_cast<std::uint16_t>(all[i]), i);  // the register value
    EXPECT_EQ(verdictName(all[i]), expected[i]);
    EXPECT_GT(verdictAdvice(all[i]).size(), 40u) << expected[i];
    advice.insert(std::string(verdictAdvice(all[i])));
  }
  EXPECT_EQ(advice.size(), all.size());  // each verdict says something of its own
  EXPECT_NE(verdictAdvice(Verdict::kInsufficientRotation).find("two different axes"),
            std::string::npos);
  EXPECT_NE(verdictAdvice(Verdict::kInsufficientDepthSpread).find("viewing direction"),
            std::string::npos);
}

TEST(Verdict, WellSpreadCellIsOkAndItsSpreadsAreTheTrueOnes) {
  const Cell cell = makeCell(40, Spread{});
  const Judged judged = solveAndJudge("well spread", cell);
  const Judgement& j = judged.judgement;
  ASSERT_EQ(j.verdict, Verdict::kOk) << j.reason;
  const TrueSpreads truth = trueSpreads(cell, judged.result);
  std::printf("    true spreads: depth %.4f, rotation %.2f deg\n", truth.depth_ratio,
              truth.rotation_deg);
  EXPECT_NEAR(j.depth_spread_ratio, truth.depth_ratio, 0.002);
  EXPECT_NEAR(j.rotation_spread_deg, truth.rotation_deg, 0.1);
  EXPECT_GT(j.depth_spread_ratio, 0.2);
  EXPECT_EQ(j.used, 40);
  EXPECT_EQ(j.outliers, 0);
  EXPECT_EQ(j.unflagged_outliers, 0);
  // Per-axis sigmas: the largest axis lies between sqrt(trace)/sqrt(3) and sqrt(trace).
  EXPECT_LE(j.sigma_mm, judged.result.camera_sigma_mm + 1e-12);
  EXPECT_GE(j.sigma_mm, judged.result.camera_sigma_mm / std::sqrt(3.0));
  EXPECT_LE(j.sigma_deg, judged.result.camera_sigma_deg + 1e-12);
  EXPECT_GT(j.sigma_deg, 0);
  // A point in the box is at least as uncertain as the camera origin along its worst axis, and
  // the rotation uncertainty, about 1 m away, adds to it.
  EXPECT_GT(j.predicted_error_mm, 0.0);
  EXPECT_LT(j.predicted_error_mm, 1.0);
  EXPECT_NE(j.reason.find("predicted pick error"), std::string::npos);
}

TEST(Verdict, EyeInHandMeasuresThroughTheFlangeCamera) {
  const Cell cell = makeCell(30, Spread{}, 0.07, 0, Mount::kEyeInHand, 4);
  const Judged judged = solveAndJudge("eye-in-hand", cell);
  const Judgement& j = judged.judgement;
  ASSERT_EQ(j.verdict, Verdict::kOk) << j.reason;
  const TrueSpreads truth = trueSpreads(cell, judged.result);
  EXPECT_NEAR(j.depth_spread_ratio, truth.depth_ratio, 0.002);
  EXPECT_NEAR(j.rotation_spread_deg, truth.rotation_deg, 0.1);
  EXPECT_EQ(j.predicted_error_mm, j.sigma_mm);  // the box does not matter eye-in-hand
}

TEST(Verdict, TooFewPoses) {
  const Judged ten = solveAndJudge("10 poses", makeCell(10, Spread{}));
  EXPECT_EQ(ten.result.status, Status::kSuccess);
  EXPECT_EQ(ten.judgement.verdict, Verdict::kTooFewSamples) << ten.judgement.reason;
  EXPECT_NE(ten.judgement.reason.find("10 samples used, at least 15 needed"), std::string::npos)
      << ten.judgement.reason;
  const Judged two = solveAndJudge("2 poses", makeCell(2, Spread{}));
  EXPECT_EQ(two.result.status, Status::kTooFewSamples);
  EXPECT_EQ(two.judgement.verdict, Verdict::kTooFewSamples) << two.judgement.reason;
}

TEST(Verdict, RotationsAboutOneAxisAreInsufficientRotation) {
  const Judged judged = solveAndJudge("one axis", makeCell(40, {.tilt_deg = 0, .spin_deg = 40}));
  EXPECT_EQ(judged.result.status, Status::kDegenerateMotion);
  EXPECT_EQ(judged.judgement.verdict, Verdict::kInsufficientRotation) << judged.judgement.reason;
}

TEST(Verdict, SmallRotationsAreInsufficientRotation) {
  const Cell cell = makeCell(40, {.tilt_deg = 5, .spin_deg = 5});
  const Judged judged = solveAndJudge("small rotations", cell);
  EXPECT_EQ(judged.result.status, Status::kSuccess) << judged.result.message;
  const Judgement& j = judged.judgement;
  EXPECT_EQ(j.verdict, Verdict::kInsufficientRotation) << j.reason;
  EXPECT_LT(j.rotation_spread_deg, 20);
  EXPECT_NEAR(j.rotation_spread_deg, trueSpreads(cell, judged.result).rotation_deg, 0.1);
  EXPECT_NE(j.reason.find("below the limit of 20 deg"), std::string::npos) << j.reason;
}

TEST(Verdict, OneDepthIsInsufficientDepthSpread) {
  const Judged judged = solveAndJudge("one depth", makeCell(40, {.depth_spread_mm = 0}));
  const Judgement& j = judged.judgement;
  EXPECT_EQ(j.verdict, Verdict::kInsufficientDepthSpread) << j.reason;
  EXPECT_LT(j.depth_spread_ratio, 0.005);  // robot noise only
  EXPECT_NE(j.reason.find("below the limit of 10 %"), std::string::npos) << j.reason;
}

TEST(Verdict, NoisyPixelsArePoorDetection) {
  const Judged judged = solveAndJudge("1.2 px noise", makeCell(40, Spread{}, 1.2));
  const Judgement& j = judged.judgement;
  EXPECT_EQ(j.verdict, Verdict::kPoorDetection) << j.reason;
  EXPECT_GT(j.rms_px, 1.0);
  EXPECT_NE(j.reason.find("above the limit of 1 px"), std::string::npos) << j.reason;
}

TEST(Verdict, ThirtyPercentCorruptPosesAreTooManyOutliers) {
  const Cell cell = makeCell(40, Spread{}, 0.07, 12);
  const Judged judged = solveAndJudge("12 of 40 corrupt", cell);
  const Judgement& j = judged.judgement;
  EXPECT_EQ(j.verdict, Verdict::kTooManyOutliers) << j.reason;
  // calibrate() flags at most a fifth (8); the other corrupt poses stay among its inliers, far
  // beyond 6 sigma, and pull the camera off by millimetres.
  const std::vector<int> flagged = testing::flaggedOutliers(judged.result);
  EXPECT_EQ(flagged.size(), 8u);
  for (int i : flagged) {
    EXPECT_NE(std::find(cell.scene.outliers.begin(), cell.scene.outliers.end(), i),
              cell.scene.outliers.end())
        << i;
  }
  EXPECT_EQ(j.outliers, 8);
  EXPECT_EQ(j.unflagged_outliers, 4);
  EXPECT_GT(testing::cameraError(judged.result, cell.scene).mm, 1.0);
  EXPECT_NE(j.reason.find("12 of 40 samples are outliers (30 %), above the limit of 20 %"),
            std::string::npos)
      << j.reason;

  // 4 corrupt poses (10 %) are all flagged and the result is good.
  const Cell few = makeCell(40, Spread{}, 0.07, 4);
  const Judged passed = solveAndJudge("4 of 40 corrupt", few);
  EXPECT_EQ(testing::flaggedOutliers(passed.result), few.scene.outliers);
  EXPECT_EQ(passed.judgement.unflagged_outliers, 0);
  EXPECT_EQ(passed.judgement.verdict, Verdict::kOk) << passed.judgement.reason;
}

TEST(Verdict, UnusableOptionsAreFailed) {
  const Cell cell = makeCell(20, Spread{});
  Options options = testing::sceneOptions(cell.scene, IntrinsicsMode::kFixed);
  options.pixel_sigma = 0;
  const Judged judged = solveAndJudge("bad options", cell, options);
  EXPECT_EQ(judged.result.status, Status::kInitialisationFailed);
  EXPECT_EQ(judged.judgement.verdict, Verdict::kFailed);
  EXPECT_NE(judged.judgement.reason.find("initialisation_failed"), std::string::npos);
}

// --- predictedPickErrorMm ---

LabelledCovariance labelled(const PoseCovariance& covariance) {
  return labelCovariance(covariance, "base_T_camera", "base");
}

const Transform kBaseTCamera = geometry::makeTransform(
    geometry::rotZ(degToRad(92)) * geometry::rotX(degToRad(172)), Eigen::Vector3d(650, -120, 1150));

double atPoint(const LabelledCovariance& c, const Eigen::Vector3d& p) {
  return predictedPickErrorMm(c, kBaseTCamera, p, p);
}

TEST(PredictedPickError, PureTranslationIsTheLargestTranslationSigma) {
  PoseCovariance covariance = PoseCovariance::Zero();
  covariance.diagonal().head<3>() = Eigen::Vector3d(0.09, 0.04, 0.01);  // 0.3, 0.2, 0.1 mm
  EXPECT_NEAR(predictedPickErrorMm(labelled(covariance), kBaseTCamera, kBoxMin, kBoxMax), 0.3,
              1e-12);
  EXPECT_EQ(predictedPickErrorMm(LabelledCovariance{}, kBaseTCamera, kBoxMin, kBoxMax), 0.0);
}

TEST(PredictedPickError, RotationAboutZGrowsWithTheDistanceFromTheAxis) {
  PoseCovariance covariance = PoseCovariance::Zero();
  const double sigma_rad = degToRad(0.01);
  covariance(5, 5) = sigma_rad * sigma_rad;
  const LabelledCovariance c = labelled(covariance);
  const Eigen::Vector3d origin = kBaseTCamera.translation();
  for (double d : {100.0, 200.0, 400.0}) {
    EXPECT_NEAR(atPoint(c, origin + Eigen::Vector3d(d, 0, 0)), sigma_rad * d, 1e-12) << d;
    EXPECT_NEAR(atPoint(c, origin + Eigen::Vector3d(0.6 * d, -0.8 * d, -900)), sigma_rad * d, 1e-12)
        << d;
  }
  EXPECT_NEAR(atPoint(c, origin + Eigen::Vector3d(0, 0, -1000)), 0.0, 1e-12);  // on the axis
  // The box's worst point is its farthest corner from the axis.
  const double farthest = std::hypot(std::max(kBoxMax.x() - origin.x(), origin.x() - kBoxMin.x()),
                                     std::max(kBoxMax.y() - origin.y(), origin.y() - kBoxMin.y()));
  EXPECT_NEAR(predictedPickErrorMm(c, kBaseTCamera, kBoxMin, kBoxMax), sigma_rad * farthest, 1e-12);
}

// Monte Carlo on the exact transforms: draw the camera's error from the raw covariance (mm, rad),
// move the camera, and see where a point seen through it ends up.
double monteCarloSigma(const PoseCovariance& covariance, const Eigen::Vector3d& p, int draws) {
  const Eigen::Matrix<double, 6, 6> l = covariance.llt().matrixL();
  std::mt19937 rng(17);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Vector3d camera_p = kBaseTCamera.inverse() * p;
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (int n = 0; n < draws; ++n) {
    Eigen::Matrix<double, 6, 1> z;
    for (int k = 0; k < 6; ++k) z(k) = gauss(rng);
    const Eigen::Matrix<double, 6, 1> e = l * z;
    const Transform base_T_camera_true =
        geometry::makeTransform(geometry::fromRotationVector(e.tail<3>()) * kBaseTCamera.linear(),
                                kBaseTCamera.translation() + e.head<3>());
    const Eigen::Vector3d dp = base_T_camera_true * camera_p - p;
    sum += dp * dp.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(sum / static_cast<double>(draws));
  return std::sqrt(eigen.eigenvalues().maxCoeff());
}

TEST(PredictedPickError, AgreesWithMonteCarloForACorrelatedCovariance) {
  // A covariance like a real solve's: ~0.1 mm and ~0.01 deg, with translation-rotation
  // correlation (the camera's position trades against its tilt).
  Eigen::Matrix<double, 6, 6> a;
  a << 0.08, 0.01, 0, 0, 0.00004, 0,  //
      0, 0.05, 0.02, -0.00006, 0, 0,  //
      0.01, 0, 0.12, 0, 0, 0.00002,   //
      0, 0, 0, 0.00012, 0.00003, 0,   //
      0, 0, 0, 0, 0.00009, 0.00001,   //
      0, 0, 0, 0, 0, 0.00015;
  const PoseCovariance covariance = a * a.transpose();
  const LabelledCovariance c = labelled(covariance);
  double worst = 0;
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(kBoxMin), Eigen::Vector3d(kBoxMax),
        Eigen::Vector3d(kBoxMin.x(), kBoxMax.y(), kBoxMin.z()), Eigen::Vector3d(650, -120, 100)}) {
    const double predicted = atPoint(c, p);
    const double sampled = monteCarloSigma(covariance, p, 40000);
    std::printf("  point (%.0f, %.0f, %.0f): predicted %.5f mm, Monte Carlo %.5f mm\n", p.x(),
                p.y(), p.z(), predicted, sampled);
    EXPECT_NEAR(predicted, sampled, 0.02 * sampled);
    worst = std::max(worst, predicted);
  }
  // The box's value is its worst point.
  EXPECT_GE(predictedPickErrorMm(c, kBaseTCamera, kBoxMin, kBoxMax), worst - 1e-12);
}

}  // namespace
}  // namespace pickcell::calibration
