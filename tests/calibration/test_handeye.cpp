// calibrate() on synthetic correspondences with known truth: a 1.92 MP camera ~1 m from a 9x7
// asymmetric circle grid (20 mm), views tilted up to 35 deg about two axes with +-150 mm of depth
// spread, 0.07 px detector noise, 0.1 mm / 0.02 deg robot noise, and gross pose errors of
// 8 mm / 2 deg on some samples. The measured numbers are printed for the report.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include <algorithm>
#include <cstdio>
#include <map>
#include <random>

#include <opencv2/calib3d.hpp>

#include "calibration/closed_form.hpp"
#include "calibration/handeye.hpp"
#include "support/handeye_scene.hpp"

namespace pickcell::calibration {
namespace {

using testing::cameraError;
using testing::flaggedOutliers;
using testing::makeScene;
using testing::PoseError;
using testing::Scene;
using testing::SceneConfig;
using testing::sceneOptions;

void print(const char* label, const Result& r, const Scene& s) {
  const PoseError e = cameraError(r, s);
  std::printf(
      "  [%s] %s: camera error %.4f mm %.5f deg (1-sigma %.4f mm %.5f deg), target error "
      "%.4f mm, rms %.4f px, %d used, %d outliers, robot sigma %.4f mm %.5f deg, pixel "
      "sigma %.4f, fx %.2f, %.3f s, %d iterations\n",
      label, std::string(statusName(r.status)).c_str(), e.mm, e.deg, r.camera_sigma_mm,
      r.camera_sigma_deg, geometry::translationDistance(r.robot_T_target, s.robot_T_target),
      r.rms_px, r.samples_used, r.outliers, r.robot_sigma_mm, r.robot_sigma_deg, r.pixel_sigma,
      r.camera.fx, r.solve_seconds, r.iterations);
}

Options exactPoses(Options options) {
  options.robot_sigma_mm = 0;
  options.robot_sigma_deg = 0;
  return options;
}

/// OpenCV's closed form (Shah) on PnP poses computed with the given intrinsics: the baseline.
PoseError openCvError(const Scene& scene, const vision::CameraIntrinsics& camera) {
  std::vector<geometry::Transform> flange, views;
  const cv::Mat k = camera.cameraMatrix();
  for (const auto& sample : scene.samples) {
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (std::size_t i = 0; i < sample.image_points.size(); ++i) {
      const auto& p = scene.object_points[static_cast<std::size_t>(sample.object_indices[i])];
      object.emplace_back(p.x(), p.y(), p.z());
      image.emplace_back(sample.image_points[i].x(), sample.image_points[i].y());
    }
    cv::Mat rvec, tvec, r;
    cv::solvePnP(object, image, k, camera.distCoeffs(), rvec, tvec, false, cv::SOLVEPNP_IPPE);
    cv::solvePnPRefineLM(object, image, k, camera.distCoeffs(), rvec, tvec);
    cv::Rodrigues(rvec, r);
    Eigen::Matrix3d rotation;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) rotation(a, b) = r.at<double>(a, b);
    }
    views.push_back(geometry::makeTransform(
        rotation, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2))));
    flange.push_back(sample.base_T_flange);
  }
  const ClosedForm cf = closedFormHandEye(scene.config.mount, flange, views);
  return {geometry::translationDistance(cf.robot_T_camera, scene.robot_T_camera),
          geometry::rotationAngleDeg(cf.robot_T_camera, scene.robot_T_camera)};
}

TEST(HandEye, FullCellWith168SamplesAndGrossPoseErrors) {
  const Scene scene = makeScene({.samples = 168, .outliers = 3, .seed = 11});
  const Options options = sceneOptions(scene, IntrinsicsMode::kRefine);
  const Result r = calibrate(scene.object_points, scene.samples, options);
  print("168 samples, refine from nominal", r, scene);
  ASSERT_EQ(r.status, Status::kSuccess) << r.message;
  EXPECT_EQ(flaggedOutliers(r), scene.outliers);
  EXPECT_EQ(r.samples_used, 165);
  const PoseError e = cameraError(r, scene);
  EXPECT_LT(e.mm, 0.12);
  EXPECT_LT(e.deg, 0.01);
  EXPECT_LT(geometry::translationDistance(r.robot_T_target, scene.robot_T_target), 0.1);
  // Intrinsics from nominal (fx 1.5 % off, no distortion) to the truth.
  EXPECT_NEAR(r.camera.fx, scene.camera.fx, 0.5);
  EXPECT_NEAR(r.camera.fy, scene.camera.fy, 0.5);
  EXPECT_NEAR(r.camera.cx, scene.camera.cx, 0.5);
  EXPECT_NEAR(r.camera.cy, scene.camera.cy, 0.5);
  EXPECT_NEAR(r.camera.distortion[0], scene.camera.distortion[0], 2e-3);
  EXPECT_NEAR(r.camera.distortion[1], scene.camera.distortion[1], 2e-2);
  // Estimated noise levels near the simulated ones; the covariance matches the actual error.
  EXPECT_NEAR(r.robot_sigma_mm, 0.1, 0.015);
  EXPECT_NEAR(r.robot_sigma_deg, 0.02, 0.003);
  EXPECT_NEAR(r.pixel_sigma, 0.07, 0.007);
  EXPECT_GT(r.camera_sigma_mm, 0.02);
  EXPECT_LT(e.mm, 3 * r.camera_sigma_mm);
  EXPECT_LT(e.deg, 3 * r.camera_sigma_deg);
  EXPECT_LT(r.rms_px, 0.12);

  // The baseline: OpenCV's closed form (Shah) on the same data, even given the true intrinsics.
  const PoseError cv_error = openCvError(scene, scene.camera);
  std::printf("  [168 samples, OpenCV Shah, true intrinsics] camera error %.4f mm %.5f deg\n",
              cv_error.mm, cv_error.deg);
  EXPECT_GT(cv_error.mm, 5 * e.mm);
}

TEST(HandEye, ReportsOutliersAndResistsThem) {
  const Scene scene = makeScene({.samples = 40, .outliers = 3, .seed = 3});
  const Options options = sceneOptions(scene, IntrinsicsMode::kFixed);
  const Result r = calibrate(scene.object_points, scene.samples, options);
  print("40 samples, 3 outliers, rejection on", r, scene);
  ASSERT_EQ(r.status, Status::kSuccess) << r.message;
  ASSERT_EQ(flaggedOutliers(r), scene.outliers);
  EXPECT_EQ(r.outliers, 3);
  for (std::size_t i = 0; i < r.samples.size(); ++i) {
    const SampleReport& s = r.samples[i];
    EXPECT_EQ(s.name, scene.samples[i].name);
    EXPECT_TRUE(s.used);
    if (s.outlier) {
      // The report gives the size of the gross error back.
      EXPECT_NEAR(s.pose_correction_mm, 8.0, 0.5) << s.name;
      EXPECT_NEAR(s.pose_correction_deg, 2.0, 0.05) << s.name;
      EXPECT_GT(s.pose_error_sigma, 50) << s.name;
      EXPECT_FALSE(s.note.empty());
    } else {
      EXPECT_LT(s.pose_error_sigma, options.outlier_sigma) << s.name;
      EXPECT_LT(s.rms_px, 0.15) << s.name;
      EXPECT_LT(s.max_px, 0.4) << s.name;
    }
  }
  const PoseError e = cameraError(r, scene);
  Options no_rejection = options;
  no_rejection.reject_outliers = false;
  const Result plain = calibrate(scene.object_points, scene.samples, no_rejection);
  print("40 samples, 3 outliers, rejection off", plain, scene);
  ASSERT_EQ(plain.status, Status::kSuccess);
  EXPECT_EQ(plain.outliers, 0);
  EXPECT_LT(e.mm, 0.2);
  EXPECT_LT(e.deg, 0.015);
  EXPECT_GT(cameraError(plain, scene).mm, 2 * e.mm);
}

// A daemon shutting down cancels a background solve: set before the call or from another thread
// while it runs, calibrate() ends with kCancelled instead of a result.
TEST(HandEye, CancelStopsTheSolve) {
  const Scene scene = makeScene({.samples = 40, .outliers = 3, .seed = 3});
  Options options = sceneOptions(scene, IntrinsicsMode::kFixed);
  std::atomic<bool> cancel{true};
  options.cancel = &cancel;
  const Result r = calibrate(scene.object_points, scene.samples, options);
  EXPECT_EQ(r.status, Status::kCancelled) << r.message;
  EXPECT_EQ(statusName(r.status), "cancelled");

  std::atomic<bool> later{false};
  options.cancel = &later;
  std::thread canceller([&later] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    later.store(true);
  });
  const auto start = std::chrono::steady_clock::now();
  const Result stopped = calibrate(scene.object_points, scene.samples, options);
  canceller.join();
  const Result full =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kFixed));
  EXPECT_EQ(full.status, Status::kSuccess);
  // Either it was cancelled, or it had finished within the 20 ms (then it is a full result).
  if (stopped.status != Status::kSuccess) {
    EXPECT_EQ(stopped.status, Status::kCancelled) << stopped.message;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  }
}

TEST(HandEye, ErrorsInVariablesBeatsExactRobotPoses) {
  // Same data, two models: recorded poses as noisy measurements vs as exact. With intrinsics
  // refined, the exact model lets the robot noise leak into the intrinsics as well.
  double eiv_mm = 0, exact_mm = 0, eiv_fx = 0, exact_fx = 0, eiv_fixed = 0, exact_fixed = 0;
  for (unsigned seed : {21u, 22u}) {
    const Scene scene = makeScene({.samples = 40, .seed = seed});
    const Options options = sceneOptions(scene, IntrinsicsMode::kRefine);
    const Result eiv = calibrate(scene.object_points, scene.samples, options);
    const Result exact = calibrate(scene.object_points, scene.samples, exactPoses(options));
    print("40 samples, refine, errors-in-variables", eiv, scene);
    print("40 samples, refine, exact poses", exact, scene);
    ASSERT_EQ(eiv.status, Status::kSuccess);
    ASSERT_EQ(exact.status, Status::kSuccess);
    eiv_mm += cameraError(eiv, scene).mm;
    exact_mm += cameraError(exact, scene).mm;
    eiv_fx += std::abs(eiv.camera.fx - scene.camera.fx);
    exact_fx += std::abs(exact.camera.fx - scene.camera.fx);
    const Options fixed = sceneOptions(scene, IntrinsicsMode::kFixed);
    const Result eiv_f = calibrate(scene.object_points, scene.samples, fixed);
    const Result exact_f = calibrate(scene.object_points, scene.samples, exactPoses(fixed));
    print("40 samples, fixed, errors-in-variables", eiv_f, scene);
    print("40 samples, fixed, exact poses", exact_f, scene);
    eiv_fixed += cameraError(eiv_f, scene).mm;
    exact_fixed += cameraError(exact_f, scene).mm;
  }
  std::printf(
      "  mean camera error: refine EIV %.4f mm vs exact %.4f mm (fx off %.2f vs %.2f px); "
      "fixed EIV %.4f mm vs exact %.4f mm\n",
      eiv_mm / 2, exact_mm / 2, eiv_fx / 2, exact_fx / 2, eiv_fixed / 2, exact_fixed / 2);
  EXPECT_LT(eiv_mm, 0.5 * exact_mm);
  EXPECT_LT(eiv_fx, 0.5 * exact_fx);
  EXPECT_LT(eiv_fixed, exact_fixed);
}

TEST(HandEye, EstimatesIntrinsicsFromScratch) {
  const Scene scene = makeScene({.samples = 40, .outliers = 2, .seed = 5});
  Options options = sceneOptions(scene, IntrinsicsMode::kEstimate);
  options.initial_intrinsics = vision::CameraIntrinsics{};
  options.initial_intrinsics.width = 1920;
  options.initial_intrinsics.height = 1200;
  const Result r = calibrate(scene.object_points, scene.samples, options);
  print("40 samples, estimate intrinsics", r, scene);
  ASSERT_EQ(r.status, Status::kSuccess) << r.message;
  EXPECT_EQ(flaggedOutliers(r), scene.outliers);
  // With 40 views the principal point is known to ~0.7 px (1 sigma), and the camera rotation
  // follows it (1 px = 0.024 deg); this seed is a 2-sigma case.
  EXPECT_NEAR(r.camera.fx, scene.camera.fx, 1.5);
  EXPECT_NEAR(r.camera.cx, scene.camera.cx, 2.0);
  EXPECT_NEAR(r.camera.cy, scene.camera.cy, 2.0);
  EXPECT_NEAR(r.camera.distortion[0], scene.camera.distortion[0], 4e-3);
  EXPECT_TRUE(r.camera.calibrated);
  EXPECT_LT(cameraError(r, scene).mm, 0.3);
  EXPECT_LT(cameraError(r, scene).deg, 3 * r.camera_sigma_deg);
  EXPECT_LT(cameraError(r, scene).deg, 0.05);
}

TEST(HandEye, ResultDoesNotDependOnSampleOrder) {
  const Scene scene = makeScene({.samples = 30, .outliers = 2, .seed = 8});
  const Options options = sceneOptions(scene, IntrinsicsMode::kRefine);
  const Result a = calibrate(scene.object_points, scene.samples, options);
  std::vector<Sample> shuffled = scene.samples;
  std::mt19937 rng(99);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  const Result b = calibrate(scene.object_points, shuffled, options);
  ASSERT_EQ(a.status, Status::kSuccess);
  ASSERT_EQ(b.status, Status::kSuccess);
  EXPECT_LT(geometry::translationDistance(a.robot_T_camera, b.robot_T_camera), 1e-6);
  EXPECT_LT(geometry::rotationAngleDeg(a.robot_T_camera, b.robot_T_camera), 1e-7);
  EXPECT_LT(geometry::translationDistance(a.robot_T_target, b.robot_T_target), 1e-6);
  EXPECT_NEAR(a.camera.fx, b.camera.fx, 1e-6);
  // Reports follow the input order of each call.
  std::map<std::string, const SampleReport*> by_name;
  for (const auto& s : a.samples) by_name[s.name] = &s;
  for (std::size_t i = 0; i < b.samples.size(); ++i) {
    EXPECT_EQ(b.samples[i].name, shuffled[i].name);
    const SampleReport& other = *by_name.at(b.samples[i].name);
    EXPECT_EQ(b.samples[i].outlier, other.outlier);
    EXPECT_NEAR(b.samples[i].rms_px, other.rms_px, 1e-9);
  }
  EXPECT_EQ(flaggedOutliers(a), scene.outliers);
}

TEST(HandEye, EyeInHand) {
  const Scene scene =
      makeScene({.mount = Mount::kEyeInHand, .samples = 40, .outliers = 2, .seed = 4});
  const Options options = sceneOptions(scene, IntrinsicsMode::kRefine);
  const Result r = calibrate(scene.object_points, scene.samples, options);
  print("eye-in-hand, 40 samples, refine", r, scene);
  ASSERT_EQ(r.status, Status::kSuccess) << r.message;
  EXPECT_EQ(r.mount, Mount::kEyeInHand);
  EXPECT_EQ(flaggedOutliers(r), scene.outliers);
  EXPECT_LT(cameraError(r, scene).mm, 0.2);
  EXPECT_LT(cameraError(r, scene).deg, 0.02);
  EXPECT_LT(geometry::translationDistance(r.robot_T_target, scene.robot_T_target), 0.2);
  EXPECT_NEAR(r.camera.fx, scene.camera.fx, 1.5);
}

TEST(HandEye, EstimatesTheRobotNoiseLevel) {
  const Scene scene = makeScene({.samples = 60, .seed = 6});
  Options options = sceneOptions(scene, IntrinsicsMode::kFixed);
  options.robot_sigma_mm = 0.3;  // both three times the truth
  options.robot_sigma_deg = 0.06;
  options.pixel_sigma = 0.2;
  const Result r = calibrate(scene.object_points, scene.samples, options);
  print("60 samples, sigmas given 3x too large, estimated", r, scene);
  ASSERT_EQ(r.status, Status::kSuccess);
  EXPECT_NEAR(r.robot_sigma_mm, 0.1, 0.02);
  EXPECT_NEAR(r.robot_sigma_deg, 0.02, 0.004);
  EXPECT_NEAR(r.pixel_sigma, 0.07, 0.01);
  EXPECT_EQ(r.outliers, 0);
  options.estimate_robot_sigma = false;
  const Result given = calibrate(scene.object_points, scene.samples, options);
  ASSERT_EQ(given.status, Status::kSuccess);
  EXPECT_DOUBLE_EQ(given.robot_sigma_mm, 0.3);
  EXPECT_DOUBLE_EQ(given.robot_sigma_deg, 0.06);
  EXPECT_DOUBLE_EQ(given.pixel_sigma, 0.2);
}

TEST(HandEye, RotationsAboutOneAxisAreDegenerate) {
  const Scene scene = makeScene({.samples = 20, .single_axis = true, .seed = 2});
  const Result r =
      calibrate(scene.object_points, scene.samples, sceneOptions(scene, IntrinsicsMode::kFixed));
  EXPECT_EQ(r.status, Status::kDegenerateMotion);
  EXPECT_NE(r.message.find("same axis"), std::string::npos) << r.message;
  EXPECT_EQ(statusName(r.status), "degenerate_motion");
}

TEST(HandEye, TooFewUsableSamples) {
  const Scene scene = makeScene({.samples = 8, .seed = 9});
  const Options fixed = sceneOptions(scene, IntrinsicsMode::kFixed);
  std::vector<Sample> two(scene.samples.begin(), scene.samples.begin() + 2);
  Result r = calibrate(scene.object_points, two, fixed);
  EXPECT_EQ(r.status, Status::kTooFewSamples);
  EXPECT_EQ(r.samples.size(), 2u);

  // Five samples are enough for the hand-eye unknowns but not to estimate intrinsics.
  std::vector<Sample> five(scene.samples.begin(), scene.samples.begin() + 5);
  EXPECT_EQ(calibrate(scene.object_points, five, fixed).status, Status::kSuccess);
  Options estimate = sceneOptions(scene, IntrinsicsMode::kEstimate);
  r = calibrate(scene.object_points, five, estimate);
  EXPECT_EQ(r.status, Status::kTooFewSamples);
  EXPECT_NE(r.message.find("estimate intrinsics"), std::string::npos) << r.message;

  // Samples with fewer than 4 points are reported unusable and do not count.
  std::vector<Sample> thin(scene.samples.begin(), scene.samples.begin() + 4);
  for (std::size_t i = 0; i < 2; ++i) {
    thin[i].image_points.resize(3);
    thin[i].object_indices.resize(3);
  }
  r = calibrate(scene.object_points, thin, fixed);
  EXPECT_EQ(r.status, Status::kTooFewSamples);
  EXPECT_FALSE(r.samples[0].used);
  EXPECT_NE(r.samples[0].note.find("3 points"), std::string::npos) << r.samples[0].note;
  EXPECT_TRUE(r.samples[2].used);
}

TEST(HandEye, InvalidOptionsAreReportedNotThrown) {
  const Scene scene = makeScene({.samples = 6, .seed = 10});
  Options options = sceneOptions(scene, IntrinsicsMode::kFixed);
  options.initial_intrinsics.fx = 0;
  const Result r = calibrate(scene.object_points, scene.samples, options);
  EXPECT_EQ(r.status, Status::kInitialisationFailed);
  EXPECT_NE(r.message.find("fx"), std::string::npos);
  Sample broken = scene.samples[0];
  broken.object_indices[0] = 1000;
  std::vector<Sample> samples = scene.samples;
  samples.push_back(broken);
  const Result with_broken =
      calibrate(scene.object_points, samples, sceneOptions(scene, IntrinsicsMode::kFixed));
  EXPECT_EQ(with_broken.status, Status::kSuccess) << with_broken.message;
  EXPECT_FALSE(with_broken.samples.back().used);
  EXPECT_NE(with_broken.samples.back().note.find("out of range"), std::string::npos);
}

}  // namespace
}  // namespace pickcell::calibration
