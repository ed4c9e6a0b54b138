#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include <ceres/cost_function.h>

#include "calibration/closed_form.hpp"
#include "calibration/cost_functions.hpp"
#include "support/handeye_scene.hpp"

namespace pickcell::calibration {
namespace {

using geometry::Transform;
using testing::fromVectors;

std::array<double, 4> quaternionOf(const Transform& t) {
  const Eigen::Quaterniond q(t.linear());
  return {q.w(), q.x(), q.y(), q.z()};
}

std::array<double, 3> translationOf(const Transform& t) {
  return {t.translation().x(), t.translation().y(), t.translation().z()};
}

struct ChainCase {
  Mount mount;
  Transform robot_T_camera;
  Transform robot_T_target;
  Transform recorded_base_T_flange;
  std::array<double, 6> correction;
};

ChainCase makeCase(Mount mount) {
  const auto scene = testing::makeScene({.mount = mount, .samples = 1, .seed = 7});
  ChainCase c{mount,
              scene.robot_T_camera,
              scene.robot_T_target,
              scene.true_base_T_flange[0],
              {0.01, -0.02, 0.015, 1.5, -0.7, 2.2}};
  // Record a pose that the correction turns back into the true one.
  c.recorded_base_T_flange =
      scene.true_base_T_flange[0] * correctionTransform(c.correction.data()).inverse();
  return c;
}

/// Projection of an object point through the chain, computed with plain Eigen transforms.
Eigen::Vector2d referencePixel(const ChainCase& c, const vision::CameraIntrinsics& camera,
                               const Eigen::Vector3d& object_point) {
  const Transform true_base_T_flange =
      c.recorded_base_T_flange * correctionTransform(c.correction.data());
  const Transform camera_T_target =
      chainCameraTTarget(c.mount, true_base_T_flange, c.robot_T_camera, c.robot_T_target);
  return vision::project(camera, camera_T_target * object_point);
}

Eigen::Vector2d functorPixel(const ChainCase& c, const vision::CameraIntrinsics& camera,
                             const Eigen::Vector3d& object_point) {
  const Transform link =
      c.mount == Mount::kEyeToHand ? c.recorded_base_T_flange : c.recorded_base_T_flange.inverse();
  const ViewReprojectionResidual residual(c.mount == Mount::kEyeInHand, link, {object_point},
                                          {Eigen::Vector2d::Zero()}, 1.0);
  const auto cq = quaternionOf(c.robot_T_camera);
  const auto ct = translationOf(c.robot_T_camera);
  const auto tq = quaternionOf(c.robot_T_target);
  const auto tt = translationOf(c.robot_T_target);
  const auto k = camera.parameters();
  Eigen::Vector2d pixel;
  residual(cq.data(), ct.data(), tq.data(), tt.data(), c.correction.data(), k.data(), pixel.data());
  return pixel;
}

class ChainTest : public ::testing::TestWithParam<Mount> {};

TEST_P(ChainTest, FunctorMatchesTheFrameChain) {
  const ChainCase c = makeCase(GetParam());
  const auto camera = testing::trueCamera();
  for (const auto& p : vision::objectPoints(testing::sceneTarget())) {
    const Eigen::Vector2d expected = referencePixel(c, camera, p);
    const Eigen::Vector2d got = functorPixel(c, camera, p);
    EXPECT_LT((got - expected).norm(), 1e-8) << expected.transpose() << " vs " << got.transpose();
    // The correction matters: without it the pixel moves by pixels.
    ChainCase uncorrected = c;
    uncorrected.correction = {};
    EXPECT_GT((functorPixel(uncorrected, camera, p) - expected).norm(), 1.0);
  }
}

TEST_P(ChainTest, AutodiffJacobianMatchesCentralDifferences) {
  const ChainCase c = makeCase(GetParam());
  const auto camera = testing::trueCamera();
  const Transform link =
      c.mount == Mount::kEyeToHand ? c.recorded_base_T_flange : c.recorded_base_T_flange.inverse();
  const Eigen::Vector3d object_point(40, 60, 0);
  const Eigen::Vector2d observed(900, 610);
  const std::unique_ptr<ceres::CostFunction> cost(ViewReprojectionResidual::Create(
      c.mount == Mount::kEyeInHand, link, {object_point}, {observed}, 0.1));
  ASSERT_EQ(cost->num_residuals(), 2);
  ASSERT_EQ(cost->parameter_block_sizes(),
            (std::vector<int32_t>{kQuaternionSize, kTranslationSize, kQuaternionSize,
                                  kTranslationSize, kCorrectionSize, kIntrinsicsSize}));
  std::array<std::vector<double>, 6> blocks;
  const auto cq = quaternionOf(c.robot_T_camera);
  const auto ct = translationOf(c.robot_T_camera);
  const auto tq = quaternionOf(c.robot_T_target);
  const auto tt = translationOf(c.robot_T_target);
  const auto k = camera.parameters();
  blocks[0].assign(cq.begin(), cq.end());
  blocks[1].assign(ct.begin(), ct.end());
  blocks[2].assign(tq.begin(), tq.end());
  blocks[3].assign(tt.begin(), tt.end());
  blocks[4].assign(c.correction.begin(), c.correction.end());
  blocks[5].assign(k.begin(), k.end());
  std::array<std::vector<double>, 6> jacobians;
  double* jacobian_ptrs[6];
  const double* parameter_ptrs[6];
  for (int b = 0; b < 6; ++b) {
    jacobians[static_cast<std::size_t>(b)].resize(2 * blocks[static_cast<std::size_t>(b)].size());
    jacobian_ptrs[b] = jacobians[static_cast<std::size_t>(b)].data();
    parameter_ptrs[b] = blocks[static_cast<std::size_t>(b)].data();
  }
  double residual[2];
  ASSERT_TRUE(cost->Evaluate(parameter_ptrs, residual, jacobian_ptrs));
  for (std::size_t b = 0; b < 6; ++b) {
    for (std::size_t j = 0; j < blocks[b].size(); ++j) {
      auto shifted = blocks;
      const double h = 1e-6 * std::max(1.0, std::abs(blocks[b][j]));
      shifted[b][j] += h;
      const double* plus_ptrs[6];
      for (std::size_t q = 0; q < 6; ++q) plus_ptrs[q] = shifted[q].data();
      double plus[2];
      cost->Evaluate(plus_ptrs, plus, nullptr);
      shifted[b][j] -= 2 * h;
      for (std::size_t q = 0; q < 6; ++q) plus_ptrs[q] = shifted[q].data();
      double minus[2];
      cost->Evaluate(plus_ptrs, minus, nullptr);
      for (std::size_t r = 0; r < 2; ++r) {
        const double numeric = (plus[r] - minus[r]) / (2 * h);
        const double analytic = jacobians[b][r * blocks[b].size() + j];
        EXPECT_NEAR(analytic, numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
            << "block " << b << " parameter " << j << " residual " << r;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Mounts, ChainTest,
                         ::testing::Values(Mount::kEyeToHand, Mount::kEyeInHand));

TEST(CostFunctions, ResidualIsPixelErrorOverSigma) {
  const ChainCase c = makeCase(Mount::kEyeToHand);
  const auto camera = testing::trueCamera();
  const Eigen::Vector3d p(20, 40, 0);
  const Eigen::Vector2d exact = referencePixel(c, camera, p);
  const Eigen::Vector2d observed = exact + Eigen::Vector2d(0.3, -0.12);
  const ViewReprojectionResidual residual(false, c.recorded_base_T_flange, {p, p},
                                          {observed, exact}, 0.05);
  const auto cq = quaternionOf(c.robot_T_camera);
  const auto ct = translationOf(c.robot_T_camera);
  const auto tq = quaternionOf(c.robot_T_target);
  const auto tt = translationOf(c.robot_T_target);
  const auto k = camera.parameters();
  ASSERT_EQ(residual.residualCount(), 4);
  double r[4];
  residual(cq.data(), ct.data(), tq.data(), tt.data(), c.correction.data(), k.data(), r);
  EXPECT_NEAR(r[0], -0.3 / 0.05, 1e-6);
  EXPECT_NEAR(r[1], 0.12 / 0.05, 1e-6);
  EXPECT_NEAR(r[2], 0.0, 1e-6);
  EXPECT_NEAR(r[3], 0.0, 1e-6);
}

TEST(CostFunctions, PriorWeighsRotationAndTranslationSeparately) {
  const double correction[6] = {0.002, 0, -0.001, 0.05, -0.3, 0};
  const double* parameters[] = {correction};
  double r[6];
  double jacobian[36];
  double* jacobians[] = {jacobian};
  const std::unique_ptr<ceres::CostFunction> prior(poseCorrectionPrior(1.0 / 0.001, 1.0 / 0.1));
  ASSERT_EQ(prior->num_residuals(), kCorrectionSize);
  ASSERT_TRUE(prior->Evaluate(parameters, r, jacobians));
  EXPECT_NEAR(r[0], 2.0, 1e-12);
  EXPECT_NEAR(r[2], -1.0, 1e-12);
  EXPECT_NEAR(r[3], 0.5, 1e-12);
  EXPECT_NEAR(r[4], -3.0, 1e-12);
  // The Jacobian is the diagonal of inverse sigmas.
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(jacobian[6 * i + j], i != j ? 0.0 : i < 3 ? 1000.0 : 10.0) << i << " " << j;
    }
  }
  const std::unique_ptr<ceres::CostFunction> translation_only(poseCorrectionPrior(0.0, 10.0));
  ASSERT_TRUE(translation_only->Evaluate(parameters, r, nullptr));
  EXPECT_EQ(r[0], 0.0);
  EXPECT_NEAR(r[4], -3.0, 1e-12);
}

TEST(CostFunctions, CorrectionRoundTripsThroughItsTransform) {
  const std::array<double, 6> correction = {0.01, -0.02, 0.015, 1.5, -0.7, 2.2};
  const auto back = correctionOf(correctionTransform(correction.data()));
  for (std::size_t k = 0; k < 6; ++k) EXPECT_NEAR(back[k], correction[k], 1e-12) << k;
  const std::array<double, 6> zero{};
  EXPECT_TRUE(correctionTransform(zero.data()).isApprox(Transform::Identity()));
}

TEST(CostFunctions, CorrectionCostMatchesTheFullViewCost) {
  const ChainCase c = makeCase(Mount::kEyeToHand);
  const auto camera = testing::trueCamera();
  const std::unique_ptr<ViewReprojectionResidual::Cost> view(ViewReprojectionResidual::Create(
      false, c.recorded_base_T_flange, {Eigen::Vector3d(20, 40, 0), Eigen::Vector3d(100, 0, 0)},
      {Eigen::Vector2d(900, 600), Eigen::Vector2d(1000, 610)}, 0.1));
  const auto cq = quaternionOf(c.robot_T_camera);
  const auto ct = translationOf(c.robot_T_camera);
  const auto tq = quaternionOf(c.robot_T_target);
  const auto tt = translationOf(c.robot_T_target);
  const auto k = camera.parameters();
  const std::unique_ptr<ceres::CostFunction> of_correction(ViewResidualOfCorrection::Create(
      view->functor(), cq.data(), ct.data(), tq.data(), tt.data(), k.data()));
  ASSERT_EQ(of_correction->num_residuals(), 4);
  ASSERT_EQ(of_correction->parameter_block_sizes(), std::vector<int32_t>{kCorrectionSize});
  const double* all[] = {cq.data(), ct.data(), tq.data(), tt.data(), c.correction.data(), k.data()};
  const double* only[] = {c.correction.data()};
  double expected[4], got[4];
  ASSERT_TRUE(view->Evaluate(all, expected, nullptr));
  ASSERT_TRUE(of_correction->Evaluate(only, got, nullptr));
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(got[i], expected[i]);
}

TEST(ClosedForm, RecoversNoiseFreeTransformsForBothMounts) {
  for (Mount mount : {Mount::kEyeToHand, Mount::kEyeInHand}) {
    const auto scene = testing::makeScene({.mount = mount,
                                           .samples = 12,
                                           .pixel_noise = 0,
                                           .robot_noise_mm = 0,
                                           .robot_noise_deg = 0});
    std::vector<Transform> flange, camera;
    for (const auto& t : scene.true_base_T_flange) {
      flange.push_back(t);
      camera.push_back(chainCameraTTarget(mount, t, scene.robot_T_camera, scene.robot_T_target));
    }
    const ClosedForm cf = closedFormHandEye(mount, flange, camera);
    ASSERT_TRUE(cf.ok) << cf.failure;
    EXPECT_LT(geometry::translationDistance(cf.robot_T_camera, scene.robot_T_camera), 1e-6);
    EXPECT_LT(geometry::rotationAngleDeg(cf.robot_T_camera, scene.robot_T_camera), 1e-6);
    EXPECT_LT(geometry::translationDistance(cf.robot_T_target, scene.robot_T_target), 1e-6);
    EXPECT_LT(geometry::rotationAngleDeg(cf.robot_T_target, scene.robot_T_target), 1e-6);
    // A recorded pose off by a known correction is given that correction back.
    const Transform d = fromVectors(Eigen::Vector3d(0.01, 0.02, -0.03), Eigen::Vector3d(1, 2, 3));
    const Transform implied = impliedCorrection(mount, flange[3] * d.inverse(), cf.robot_T_camera,
                                                cf.robot_T_target, camera[3]);
    EXPECT_LT((implied.matrix() - d.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(ClosedForm, RobustStartDropsGrossPoseErrors) {
  const auto scene = testing::makeScene({.samples = 30, .outliers = 3});
  std::vector<Transform> flange, camera;
  for (std::size_t i = 0; i < scene.samples.size(); ++i) {
    flange.push_back(scene.samples[i].base_T_flange);
    camera.push_back(chainCameraTTarget(Mount::kEyeToHand, scene.true_base_T_flange[i],
                                        scene.robot_T_camera, scene.robot_T_target));
  }
  const ClosedForm cf = robustClosedFormHandEye(Mount::kEyeToHand, flange, camera);
  ASSERT_TRUE(cf.ok);
  EXPECT_EQ(cf.inconsistent, scene.outliers);
  EXPECT_LT(geometry::translationDistance(cf.robot_T_camera, scene.robot_T_camera), 2.0);
}

TEST(MotionCheck, TellsOneAxisFromTwo) {
  const auto good = testing::makeScene({.samples = 10});
  const auto bad = testing::makeScene({.samples = 10, .single_axis = true});
  auto poses = [](const testing::Scene& s) {
    std::vector<Transform> p;
    for (const auto& sample : s.samples) p.push_back(sample.base_T_flange);
    return p;
  };
  const MotionCheck ok = checkMotion(poses(good));
  EXPECT_TRUE(ok.ok) << ok.message;
  EXPECT_GT(ok.axis_spread_deg, 30);
  const MotionCheck degenerate = checkMotion(poses(bad));
  EXPECT_FALSE(degenerate.ok);
  EXPECT_NE(degenerate.message.find("same axis"), std::string::npos) << degenerate.message;
  const MotionCheck still = checkMotion({Transform::Identity(), Transform::Identity()});
  EXPECT_FALSE(still.ok);
  EXPECT_EQ(still.significant_pairs, 0);
}

}  // namespace
}  // namespace pickcell::calibration
