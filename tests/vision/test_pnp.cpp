// PnP against known poses: exact and noisy synthetic correspondences, rendered images end to end,
// the real AprilTag images against ViSP's own pose, and degenerate input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/pnp.hpp"
#include "sim/render.hpp"
#include "vision/target.hpp"
#include "support/test_scenes.hpp"

namespace pickcell::vision {
using namespace pickcell::sim;  // the renderer draws the test images
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::rotationAngleDeg;
using geometry::rotX;
using geometry::rotY;
using geometry::rotZ;
using geometry::Transform;
using geometry::translationDistance;

// ViSP pose vector [tx ty tz (m), theta-u (rad)] as a transform in mm.
Transform thetaUPose(const std::vector<double>& v) {
  const Vector3d tu(v[3], v[4], v[5]);
  const double angle = tu.norm();
  const geometry::Matrix3 r = angle > 0 ? Eigen::AngleAxisd(angle, tu / angle).toRotationMatrix()
                                        : geometry::Matrix3::Identity();
  return makeTransform(r, 1000.0 * Vector3d(v[0], v[1], v[2]));
}

Transform poseAt1m() {
  return makeTransform(rotZ(degToRad(12)) * rotX(degToRad(28)) * rotY(degToRad(-10)),
                       Vector3d(-60.0, 35.0, 1000.0));
}

Detection project(const CameraIntrinsics& camera, const std::vector<Vector3d>& obj,
                  const Transform& camera_T_target, double noise_px, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, noise_px);
  Detection d;
  d.found = true;
  for (std::size_t k = 0; k < obj.size(); ++k) {
    Vector2d p = vision::project(camera, camera_T_target * obj[k]);
    if (noise_px > 0) p += Vector2d(noise(*rng), noise(*rng));
    d.image_points.push_back(p);
    d.object_indices.push_back(static_cast<int>(k));
  }
  return d;
}

TEST(Pnp, ExactCorrespondencesGiveTheExactPose) {
  const CameraIntrinsics camera = testing::fullHdCamera(0.01);
  const auto obj = objectPoints(testing::asymmetricGrid());
  std::mt19937_64 rng(1);
  const Transform truth = poseAt1m();
  const PnpResult r = estimatePose(camera, obj, project(camera, obj, truth, 0.0, &rng));
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(r.rms_px, 1e-6);
  EXPECT_LT(translationDistance(r.camera_T_target, truth), 1e-4);
  EXPECT_LT(rotationAngleDeg(r.camera_T_target, truth), 1e-5);
}

TEST(Pnp, NoisyCorrespondencesStayClose) {
  const CameraIntrinsics camera = testing::fullHdCamera(0.01);
  const auto obj = objectPoints(testing::asymmetricGrid());
  std::mt19937_64 rng(2);
  const Transform truth = poseAt1m();
  double worst_mm = 0;
  double worst_deg = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const PnpResult r = estimatePose(camera, obj, project(camera, obj, truth, 0.05, &rng));
    ASSERT_TRUE(r.ok) << r.failure;
    // RMS of the 2-D residual: about sqrt(2) * 0.05 px less the 6 fitted degrees of freedom.
    EXPECT_NEAR(r.rms_px, 0.068, 0.015);
    worst_mm = std::max(worst_mm, translationDistance(r.camera_T_target, truth));
    worst_deg = std::max(worst_deg, rotationAngleDeg(r.camera_T_target, truth));
  }
  std::printf(
      "[ report ] PnP, 44 points at 1 m, 0.05 px noise: worst of 20 trials %.3f mm, "
      "%.4f deg\n",
      worst_mm, worst_deg);
  EXPECT_LT(worst_mm, 0.5);
  EXPECT_LT(worst_deg, 0.05);
}

TEST(Pnp, NonCoplanarPointsAndSubsets) {
  // Two tags on different planes (a folded board), and a detection with only some points.
  TargetSpec t;
  t.type = TargetType::kAprilTag;
  AprilTagSpec a;
  a.id = 1;
  a.size_mm = 40;
  AprilTagSpec b = a;
  b.id = 2;
  b.board_T_tag = makeTransform(rotY(degToRad(40)), Vector3d(80, 0, 10));
  t.tags = {a, b};
  const auto obj = objectPoints(t);
  const CameraIntrinsics camera = testing::fullHdCamera(0.01);
  std::mt19937_64 rng(3);
  const Transform truth = makeTransform(rotX(degToRad(-15)), Vector3d(10, 5, 600));
  Detection d = project(camera, obj, truth, 0.0, &rng);
  PnpResult r = estimatePose(camera, obj, d);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(translationDistance(r.camera_T_target, truth), 1e-4);
  // Only the second tag, indices 4..7.
  d.image_points.erase(d.image_points.begin(), d.image_points.begin() + 4);
  d.object_indices.erase(d.object_indices.begin(), d.object_indices.begin() + 4);
  r = estimatePose(camera, obj, d);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(translationDistance(r.camera_T_target, truth), 1e-3);
  EXPECT_LT(rotationAngleDeg(r.camera_T_target, truth), 1e-4);
}

TEST(Pnp, DegenerateInputReturnsAReason) {
  const CameraIntrinsics camera = testing::fullHdCamera(0.01);
  const auto obj = objectPoints(testing::asymmetricGrid());
  std::mt19937_64 rng(4);
  Detection d = project(camera, obj, poseAt1m(), 0.0, &rng);
  Detection three = d;
  three.image_points.resize(3);
  three.object_indices.resize(3);
  PnpResult r = estimatePose(camera, obj, three);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("too few points"), std::string::npos) << r.failure;

  Detection out_of_range = d;
  out_of_range.object_indices[5] = 44;
  r = estimatePose(camera, obj, out_of_range);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("out of range"), std::string::npos) << r.failure;

  Detection not_found;
  not_found.failure = "target not found: 3 of 44 circles";
  r = estimatePose(camera, obj, not_found);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("3 of 44"), std::string::npos) << r.failure;

  // Collinear points: one row of a symmetric grid.
  std::vector<Vector3d> line;
  for (int k = 0; k < 6; ++k) line.emplace_back(20.0 * k, 0, 0);
  r = estimatePose(camera, line, project(camera, line, poseAt1m(), 0.0, &rng));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("collinear"), std::string::npos) << r.failure;

  Detection mismatched = d;
  mismatched.object_indices.pop_back();
  EXPECT_FALSE(estimatePose(camera, obj, mismatched).ok);
}

TEST(Pnp, RenderedImageEndToEnd) {
  const CameraIntrinsics camera = testing::fullHdCamera(0.01);
  const TargetSpec t = testing::asymmetricGrid();
  const auto obj = objectPoints(t);
  const PixelRayGrid rays(camera);
  std::mt19937_64 rng(5);
  RenderOptions o;  // blur 0.6 px, noise 2 grey levels
  double worst_mm = 0;
  double worst_deg = 0;
  double worst_rms = 0;
  const Transform poses[] = {poseAt1m(), makeTransform(rotZ(degToRad(-5)) * rotY(degToRad(30)),
                                                       Vector3d(40.0, -20.0, 950.0))};
  for (const Transform& truth : poses) {
    const Detection d = detectTarget(renderTarget(rays, t, truth, o, rng), t);
    ASSERT_TRUE(d.found) << d.failure;
    const PnpResult r = estimatePose(camera, obj, d);
    ASSERT_TRUE(r.ok) << r.failure;
    worst_mm = std::max(worst_mm, translationDistance(r.camera_T_target, truth));
    worst_deg = std::max(worst_deg, rotationAngleDeg(r.camera_T_target, truth));
    worst_rms = std::max(worst_rms, r.rms_px);
  }
  std::printf(
      "[ report ] detect + PnP on rendered 1920x1200 images at 1 m: worst %.3f mm, "
      "%.4f deg, rms %.3f px\n",
      worst_mm, worst_deg, worst_rms);
  EXPECT_LT(worst_rms, 0.1);
  EXPECT_LT(worst_mm, 1.0);
  EXPECT_LT(worst_deg, 0.1);
}

TEST(PnpReal, AprilTagMatchesViSPsOwnPose) {
  // The eye-to-hand images' factory intrinsics (franka_camera.xml, no distortion).
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 607.5931396484375;
  camera.fy = 607.574951171875;
  camera.cx = 323.46282958984375;
  camera.cy = 243.25529479980469;
  TargetSpec t;
  t.type = TargetType::kAprilTag;
  AprilTagSpec tag;
  tag.id = 10;
  tag.size_mm = 48.0;
  t.tags = {tag};
  const cv::Mat image = cv::imread(
      std::string(PICKCELL_DATA_DIR) + "/visp/data-eye-to-hand/franka_image-1.png",
      cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const PnpResult r = estimatePose(camera, objectPoints(t), detectTarget(image, t));
  ASSERT_TRUE(r.ok) << r.failure;
  // vpDetectorAprilTag::getPose() on the same image with setZAlignedWithCameraAxis(true) (ViSP
  // 3.5, HOMOGRAPHY_VIRTUAL_VS), translation converted to mm: the tag frame and corner order of
  // objectPoints() must give the same pose.
  geometry::Matrix4 visp;
  visp << -0.9968912874, 0.07652938095, -0.01873539064, 30.57071265,  //
      -0.07877619824, -0.9637913321, 0.2547559199, 35.21158563,       //
      0.001439305744, 0.2554398598, 0.9668238756, 212.9600771,        //
      0, 0, 0, 1;
  const Transform reference = geometry::orthonormalised(visp);
  std::printf("[ report ] real AprilTag image 1: rms %.3f px, vs ViSP getPose %.3f mm %.3f deg\n",
              r.rms_px, translationDistance(r.camera_T_target, reference),
              rotationAngleDeg(r.camera_T_target, reference));
  EXPECT_LT(r.rms_px, 0.5);
  EXPECT_LT(translationDistance(r.camera_T_target, reference), 2.0);
  EXPECT_LT(rotationAngleDeg(r.camera_T_target, reference), 1.0);
}

// A ViSP pose vector file (franka_pose_rPe_N.yaml: tx ty tz in m, theta-u in rad) as a
// transform in mm. A tiny reader: six numbers after "data:".
Transform readVispPose(const std::string& path) {
  std::ifstream in(path);
  std::string text;
  for (std::string line; std::getline(in, line);) text += line + "\n";
  std::vector<double> v;
  std::size_t at = text.find("data:");
  while (at != std::string::npos && v.size() < 6) {
    at = text.find('[', at);
    if (at == std::string::npos) break;
    v.push_back(std::stod(text.substr(at + 1)));
    ++at;
  }
  EXPECT_EQ(v.size(), 6u) << path;
  v.resize(6, 0.0);
  return thetaUPose(v);
}

TEST(PnpReal, ChessboardEyeInHandIsOneFixedBoard) {
  // Eye-in-hand: the board is fixed, so base_T_board = base_T_flange * flange_T_camera *
  // camera_T_board must come out the same in all 8 images. A flipped point order in any image
  // would turn its board by 180 degrees.
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 607.5931396484375;
  camera.fy = 607.574951171875;
  camera.cx = 323.46282958984375;
  camera.cy = 243.25529479980469;
  TargetSpec t;
  t.type = TargetType::kChessboard;
  t.rows = 6;
  t.cols = 9;
  t.spacing_mm = 23.6;
  const auto obj = objectPoints(t);
  // The ViSP team's published eMc (README of the dataset).
  const Transform flange_T_camera =
      thetaUPose({0.05772, -0.03392, -0.04228, 0.001784, 0.009174, 1.581782});
  const std::string dir = std::string(PICKCELL_DATA_DIR) + "/visp/data-eye-in-hand/";
  std::vector<Transform> base_T_board;
  for (int n = 1; n <= 8; ++n) {
    const cv::Mat image =
        cv::imread(dir + "franka_image-" + std::to_string(n) + ".png", cv::IMREAD_GRAYSCALE);
    const Detection d = detectTarget(image, t);
    ASSERT_TRUE(d.found) << "image " << n << ": " << d.failure;
    const PnpResult r = estimatePose(camera, obj, d);
    ASSERT_TRUE(r.ok) << r.failure;
    // Factory intrinsics without distortion: a fraction of a pixel, not hundredths.
    EXPECT_LT(r.rms_px, 1.0) << "image " << n;
    const Transform base_T_flange =
        readVispPose(dir + "franka_pose_rPe_" + std::to_string(n) + ".yaml");
    base_T_board.push_back(base_T_flange * flange_T_camera * r.camera_T_target);
  }
  double worst_mm = 0;
  double worst_deg = 0;
  for (std::size_t k = 1; k < base_T_board.size(); ++k) {
    worst_mm = std::max(worst_mm, translationDistance(base_T_board[k], base_T_board[0]));
    worst_deg = std::max(worst_deg, rotationAngleDeg(base_T_board[k], base_T_board[0]));
  }
  std::printf(
      "[ report ] eye-in-hand chessboard, base_T_board over 8 images: worst deviation "
      "from image 1 %.1f mm, %.2f deg\n",
      worst_mm, worst_deg);
  // The published calibration's residuals are ~5 mm and ~0.5 deg; a flip would be ~180 deg.
  EXPECT_LT(worst_deg, 3.0);
  EXPECT_LT(worst_mm, 20.0);
}

}  // namespace
}  // namespace pickcell::vision

namespace pickcell::vision {
namespace {

CameraIntrinsics pinholeCamera() {
  return testing::makeCamera(1920, 1200, 2400.0, 2398.0, 963.5, 597.2, {0, 0, 0, 0, 0});
}

// A pose that puts the board's centre at `centre_in_camera` (mm).
Transform centredPose(const geometry::Matrix3& rotation, const std::vector<Vector3d>& obj,
                      const Vector3d& centre_in_camera) {
  Vector3d centre = Vector3d::Zero();
  for (const auto& p : obj) centre += p;
  centre /= static_cast<double>(obj.size());
  return makeTransform(rotation, centre_in_camera - rotation * centre);
}

// The image centre of a rendered circle is not the projection of its centre: the detector finds
// the former, and circleImageCentreShift predicts it. Close, tilted views of large circles make
// the difference plain (0.4 px here). No lens distortion: its curvature over such a large circle
// (40 px radius) would add a few hundredths of a pixel that the model leaves out.
TEST(CircleImageCentre, PredictsTheDetectedCentresOfRenderedCircles) {
  const CameraIntrinsics camera = pinholeCamera();
  TargetSpec t = testing::makeGrid(TargetType::kCirclesAsymmetric, 7, 4, 30.0, 20.0);
  const auto obj = objectPoints(t);
  const sim::PixelRayGrid rays(camera);
  sim::RenderOptions o;
  o.noise_sigma = 0;  // the bias, not the noise, is under test
  std::mt19937_64 rng(3);
  const Transform camera_T_target = centredPose(rotY(degToRad(40)) * rotX(degToRad(-25)), obj,
                                                Vector3d(20.0, -15.0, 550.0));
  const Detection d = detectTarget(sim::renderTarget(rays, t, camera_T_target, o, rng), t);
  ASSERT_TRUE(d.found) << d.failure;
  const double radius_sq = 100.0;
  const Eigen::Matrix3d& r = camera_T_target.linear();
  double projected_sum = 0, predicted_sum = 0;
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    Vector3d p = camera_T_target * obj[static_cast<std::size_t>(d.object_indices[k])];
    projected_sum += (vision::project(camera, p) - d.image_points[k]).norm();
    double dx = 0, dy = 0;
    circleImageCentreShift(r(2, 0), r(2, 1), p.z(), radius_sq, &dx, &dy);
    p += r.col(0) * dx + r.col(1) * dy;
    predicted_sum += (vision::project(camera, p) - d.image_points[k]).norm();
  }
  const double n = static_cast<double>(d.image_points.size());
  std::printf("[ report ] mean distance to the detected centres: projected centre %.4f px, "
              "predicted image centre %.4f px\n",
              projected_sum / n, predicted_sum / n);
  EXPECT_GT(projected_sum / n, 0.05);
  EXPECT_LT(predicted_sum / n, 0.25 * projected_sum / n);
}

// PnP on circle grids: the shift of the image centres is nearly the same for every circle of a
// view, so a plain PnP absorbs it by moving the board sideways by about r^2 / z * sin(tilt)
// (0.05 mm here), on every view the same way; with the model only noise remains.
TEST(Pnp, CircleModelRemovesTheBiasOfTheBoardPosition) {
  const CameraIntrinsics camera = pinholeCamera();
  const TargetSpec t = testing::makeGrid(TargetType::kCirclesAsymmetric, 9, 5, 25.0, 15.0);
  const auto obj = objectPoints(t);
  const sim::PixelRayGrid rays(camera);
  sim::RenderOptions o;
  std::mt19937_64 rng(11);
  double plain_sum = 0, modelled_sum = 0;
  const int renders = 6;
  for (int i = 0; i < renders; ++i) {
    const Transform truth = centredPose(rotY(degToRad(35 - 4 * i)) * rotX(degToRad(20)), obj,
                                        Vector3d(-30.0 + 10 * i, 10.0, 600.0));
    const Detection d = detectTarget(sim::renderTarget(rays, t, truth, o, rng), t);
    ASSERT_TRUE(d.found) << d.failure;
    const PnpResult plain = estimatePose(camera, obj, d);
    const PnpResult modelled = estimatePose(camera, obj, d, featureRadiusMm(t));
    ASSERT_TRUE(plain.ok && modelled.ok);
    plain_sum += translationDistance(plain.camera_T_target, truth);
    modelled_sum += translationDistance(modelled.camera_T_target, truth);
    EXPECT_LT(modelled.rms_px, 0.05);
  }
  std::printf("[ report ] mean board position error over %d renders: plain %.4f mm, circle "
              "model %.4f mm\n",
              renders, plain_sum / renders, modelled_sum / renders);
  EXPECT_GT(plain_sum / renders, 0.03);
  EXPECT_LT(modelled_sum / renders, 0.5 * plain_sum / renders);
}

TEST(Pnp, FeatureRadiusIsHalfTheDiameterForCirclesOnly) {
  EXPECT_DOUBLE_EQ(featureRadiusMm(testing::asymmetricGrid()),
                   testing::asymmetricGrid().diameter_mm / 2.0);
  TargetSpec board = testing::asymmetricGrid();
  board.type = TargetType::kChessboard;
  EXPECT_EQ(featureRadiusMm(board), 0.0);
  board.type = TargetType::kAprilTag;
  EXPECT_EQ(featureRadiusMm(board), 0.0);
}

}  // namespace
}  // namespace pickcell::vision
