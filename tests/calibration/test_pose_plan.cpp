// The pose planner: every planned view checked by projecting the board (and by rendering and
// detecting it), the flange inside the reach box, spread in depth and in tilt about two axes,
// determinism, clear refusals; suggestOrder's documented heuristic.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>

#include <Eigen/Eigenvalues>

#include "calibration/handeye.hpp"
#include "calibration/pose_plan.hpp"
#include "sim/render.hpp"
#include "support/handeye_scene.hpp"
#include "vision/detector.hpp"

namespace pickcell::calibration {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::radToDeg;
using geometry::rotX;
using geometry::rotY;
using geometry::rotZ;
using geometry::Transform;

// The cell of tests/support/handeye_scene.hpp: a camera 1.15 m above the table looking down,
// a 7 x 9 asymmetric circle grid on the flange, datasheet intrinsics.
PlanRequest cellRequest() {
  PlanRequest r;
  r.camera = testing::nominalCamera();
  r.base_T_camera = makeTransform(rotZ(degToRad(92)) * rotX(degToRad(172)) * rotY(degToRad(4)),
                                  Vector3d(650, -120, 1150));
  r.target = testing::sceneTarget();
  r.flange_T_target =
      makeTransform(rotZ(degToRad(7)) * rotX(degToRad(-3)), Vector3d(-165, -58, 42));
  r.reach_min = Vector3d(300, -500, -200);
  r.reach_max = Vector3d(1000, 300, 750);
  return r;
}

double marginOf(const PlanRequest& r) {
  return r.margin_px > 0 ? r.margin_px : 0.05 * std::min(r.camera.width, r.camera.height);
}

// Tilt of each pose as a 2-vector: the board normal's direction off the optical axis (deg).
std::vector<Vector2d> tiltVectors(const std::vector<PlannedPose>& poses) {
  std::vector<Vector2d> tilts;
  for (const auto& p : poses) {
    const Vector3d n = p.camera_T_target.linear().col(2);
    const double tilt = radToDeg(std::acos(std::clamp(n.z(), -1.0, 1.0)));
    const Vector2d dir =
        n.head<2>().norm() > 1e-12 ? Vector2d(n.head<2>().normalized()) : Vector2d(1, 0);
    tilts.push_back(tilt * dir);
  }
  return tilts;
}

// Standard deviations along the principal axes of the tilt vectors, larger first.
Vector2d tiltPrincipalDeg(const std::vector<PlannedPose>& poses) {
  const auto tilts = tiltVectors(poses);
  Vector2d mean = Vector2d::Zero();
  for (const auto& t : tilts) mean += t / static_cast<double>(tilts.size());
  Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
  for (const auto& t : tilts) c += (t - mean) * (t - mean).transpose() / double(tilts.size());
  const Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(c).eigenvalues();
  return {std::sqrt(ev(1)), std::sqrt(ev(0))};
}

TEST(PosePlan, EveryPoseShowsTheWholeBoardInsideTheMarginWithTheFlangeInTheBox) {
  const PlanRequest r = cellRequest();
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  ASSERT_EQ(plan.poses.size(), 30u);
  const double margin = marginOf(r);
  const auto points = vision::objectPoints(r.target);
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    const PlannedPose& p = plan.poses[i];
    SCOPED_TRACE("pose " + std::to_string(i));
    Vector2d lo = Vector2d::Constant(1e9);
    Vector2d hi = -lo;
    for (const Vector3d& point : points) {
      const Vector3d in_camera = p.camera_T_target * point;
      ASSERT_GT(in_camera.z(), 0);
      const Vector2d px = vision::project(r.camera, in_camera);
      EXPECT_GE(px.x(), margin);
      EXPECT_GE(px.y(), margin);
      EXPECT_LE(px.x(), r.camera.width - 1 - margin);
      EXPECT_LE(px.y(), r.camera.height - 1 - margin);
      lo = lo.cwiseMin(px);
      hi = hi.cwiseMax(px);
    }
    EXPECT_GE((hi - lo).maxCoeff(), 0.25 * 1200);  // usable scale
    // The flange pose is the one that shows this view, and its origin is inside the box.
    const Transform expected = r.base_T_camera * p.camera_T_target * r.flange_T_target.inverse();
    EXPECT_LT((expected.matrix() - p.base_T_flange.matrix()).cwiseAbs().maxCoeff(), 1e-6);
    const Vector3d flange = p.base_T_flange.translation();
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(flange[k], r.reach_min[k]);
      EXPECT_LE(flange[k], r.reach_max[k]);
    }
    // Facing the camera: the board normal within max_tilt_deg of the optical axis.
    const double tilt = radToDeg(std::acos(p.camera_T_target.linear()(2, 2)));
    EXPECT_LE(tilt, r.max_tilt_deg + 1e-9);
    EXPECT_NEAR(tilt, p.tilt_deg, 1e-6);
    EXPECT_GE(p.depth_mm, plan.depth_min_mm - 1e-9);
    EXPECT_LE(p.depth_mm, plan.depth_max_mm + 1e-9);
  }
}

TEST(PosePlan, SpreadsDepthOverTheUsableRangeAndTiltsAboutTwoAxes) {
  const Plan plan = planPoses(cellRequest());
  ASSERT_TRUE(plan.ok) << plan.message;
  double lo = 1e9, hi = 0, mean = 0, turn_lo = 1e9, turn_hi = -1e9;
  for (const auto& p : plan.poses) {
    lo = std::min(lo, p.depth_mm);
    hi = std::max(hi, p.depth_mm);
    mean += p.depth_mm / static_cast<double>(plan.poses.size());
    turn_lo = std::min(turn_lo, p.turn_deg);
    turn_hi = std::max(turn_hi, p.turn_deg);
  }
  const Vector2d principal = tiltPrincipalDeg(plan.poses);
  std::printf(
      "plan: depth %.0f..%.0f mm, spread %.0f %% of mean %.0f mm (usable %.0f..%.0f); "
      "tilt principal sd %.1f, %.1f deg; turn %.0f..%.0f deg\n",
      lo, hi, 100 * (hi - lo) / mean, mean, plan.depth_min_mm, plan.depth_max_mm, principal(0),
      principal(1), turn_lo, turn_hi);
  EXPECT_GE(hi - lo, 0.3 * mean);
  // Stratified over the usable range: the ends are reached to within two strata.
  const double stratum = (plan.depth_max_mm - plan.depth_min_mm) / 30;
  EXPECT_LT(lo - plan.depth_min_mm, 2 * stratum);
  EXPECT_LT(plan.depth_max_mm - hi, 2 * stratum);
  EXPECT_GT(principal(1), 10.0);  // both tilt directions, not one
  EXPECT_LT(turn_lo, -40);
  EXPECT_GT(turn_hi, 40);
  EXPECT_NE(plan.message.find("30 poses"), std::string::npos) << plan.message;
}

TEST(PosePlan, TheSameSeedGivesTheSamePlanAnotherSeedAnother) {
  PlanRequest r = cellRequest();
  r.count = 12;
  const Plan a = planPoses(r);
  const Plan b = planPoses(r);
  r.seed = 2;
  const Plan c = planPoses(r);
  ASSERT_TRUE(a.ok && b.ok && c.ok) << a.message << c.message;
  ASSERT_EQ(a.poses.size(), b.poses.size());
  for (std::size_t i = 0; i < a.poses.size(); ++i) {
    EXPECT_EQ(a.poses[i].base_T_flange.matrix(), b.poses[i].base_T_flange.matrix());
  }
  EXPECT_GT(geometry::translationDistance(a.poses[0].base_T_flange, c.poses[0].base_T_flange) +
                geometry::rotationAngleDeg(a.poses[0].base_T_flange, c.poses[0].base_T_flange),
            1.0);
}

TEST(PosePlan, RefusesACellThatAdmitsNoPoseAndSaysWhatLimitsIt) {
  PlanRequest behind = cellRequest();
  behind.reach_min = Vector3d(300, -500, 1300);  // above the camera, which looks down
  behind.reach_max = Vector3d(1000, 300, 1600);
  const Plan a = planPoses(behind);
  EXPECT_FALSE(a.ok);
  EXPECT_NE(a.message.find("behind the camera"), std::string::npos) << a.message;

  PlanRequest close = cellRequest();  // the flange within 250 mm of the lens
  close.reach_min = Vector3d(550, -220, 850);
  close.reach_max = Vector3d(750, -20, 1000);
  const Plan b = planPoses(close);
  EXPECT_FALSE(b.ok);
  EXPECT_NE(b.message.find("too big for the view at any reachable depth"), std::string::npos)
      << b.message;

  PlanRequest aside = cellRequest();  // 3 m to the side of the camera
  aside.reach_min = Vector3d(3300, -500, -200);
  aside.reach_max = Vector3d(3700, 300, 750);
  const Plan c = planPoses(aside);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.message.find("outside the camera's view"), std::string::npos) << c.message;

  // 300 points 2 mm apart in a row: 8 px apart only where the row no longer fits the image.
  PlanRequest small_board = cellRequest();
  small_board.target = testing::makeGrid(vision::TargetType::kCirclesSymmetric, 2, 300, 2, 1);
  const Plan d = planPoses(small_board);
  EXPECT_FALSE(d.ok);
  EXPECT_NE(d.message.find("does not fit this camera at any depth"), std::string::npos)
      << d.message;

  PlanRequest inverted = cellRequest();
  inverted.reach_min.y() = 400;
  const Plan e = planPoses(inverted);
  EXPECT_FALSE(e.ok);
  EXPECT_NE(e.message.find("y min 400 mm is above its max 300 mm"), std::string::npos) << e.message;
}

TEST(PosePlan, RefusesABoxTooThinAlongTheOpticalAxis) {
  PlanRequest r = cellRequest();  // a 20 x 20 x 2 mm box under the camera
  r.reach_min = Vector3d(640, -130, 300);
  r.reach_max = Vector3d(660, -110, 302);
  r.max_tilt_deg = 5;
  const Plan plan = planPoses(r);
  EXPECT_FALSE(plan.ok);
  EXPECT_NE(plan.message.find("too small along the camera's optical axis"), std::string::npos)
      << plan.message;
  EXPECT_GT(plan.depth_max_mm, plan.depth_min_mm);
}

double walkLength(const std::vector<PlannedPose>& poses, const std::vector<std::size_t>& order) {
  double length = 0;
  for (std::size_t k = 1; k < order.size(); ++k) {
    const auto& a = poses[order[k - 1]].base_T_flange;
    const auto& b = poses[order[k]].base_T_flange;
    length += geometry::translationDistance(a, b) + 5 * geometry::rotationAngleDeg(a, b);
  }
  return length;
}

TEST(PosePlan, OrdersThePosesForAShortWalk) {
  const Plan plan = planPoses(cellRequest());
  ASSERT_TRUE(plan.ok) << plan.message;
  std::vector<std::size_t> order(plan.poses.size());
  std::iota(order.begin(), order.end(), 0);
  const double planned = walkLength(plan.poses, order);
  std::mt19937 rng(7);
  double shuffled = 0;
  for (int k = 0; k < 20; ++k) {
    std::shuffle(order.begin(), order.end(), rng);
    shuffled += walkLength(plan.poses, order) / 20;
  }
  std::printf("walk: %.0f (mm + 5 mm/deg) in plan order, %.0f shuffled\n", planned, shuffled);
  EXPECT_LT(planned, 0.6 * shuffled);
}

TEST(PosePlan, SixtyPosesPlanQuickly) {
  PlanRequest r = cellRequest();
  r.count = 60;
  const auto start = std::chrono::steady_clock::now();
  const Plan plan = planPoses(r);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(plan.ok) << plan.message;
  std::printf("60 poses planned in %.3f s: %s\n", seconds, plan.message.c_str());
  EXPECT_LT(seconds, 2.0);
}

// Renders every planned view through the true lens (not the datasheet one the plan used) and
// checks that the detector finds every point.
void expectDetectedInEveryPose(PlanRequest r) {
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  const vision::CameraIntrinsics lens = testing::trueCamera();
  const sim::PixelRayGrid rays(lens);
  std::mt19937_64 rng(3);
  const auto points = static_cast<std::size_t>(r.target.pointCount());
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    const cv::Mat image = sim::renderTarget(rays, r.target, plan.poses[i].camera_T_target, {}, rng);
    const vision::Detection d = vision::detectTarget(image, r.target);
    EXPECT_TRUE(d.found) << "pose " << i << " (depth " << plan.poses[i].depth_mm << ", tilt "
                         << plan.poses[i].tilt_deg << ", turn " << plan.poses[i].turn_deg
                         << "): " << d.failure;
    EXPECT_EQ(d.image_points.size(), d.found ? points : 0u);
  }
}

TEST(PosePlan, TheDetectorFindsTheBoardInEveryRenderedPose) {
  PlanRequest r = cellRequest();
  r.count = 20;
  expectDetectedInEveryPose(r);
}

TEST(PosePlan, SymmetricBoardsStayWithinTheDetectorsPointOrderLimits) {
  PlanRequest r = cellRequest();
  r.count = 12;
  r.seed = 5;
  r.target = testing::makeGrid(vision::TargetType::kCirclesSymmetric, 6, 8, 25, 12);
  expectDetectedInEveryPose(r);
}

// Correspondences for views of the cell (the request's transforms taken as the truth): the true
// lens, 0.07 px detector noise, 0.1 mm / 0.02 deg robot noise.
std::vector<Sample> samplesFor(const PlanRequest& r, const std::vector<Transform>& views,
                               unsigned seed) {
  const vision::CameraIntrinsics lens = testing::trueCamera();
  const auto points = vision::objectPoints(r.target);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<Sample> samples;
  for (const Transform& camera_T_target : views) {
    Sample s;
    s.name = "view_" + std::to_string(samples.size());
    for (std::size_t k = 0; k < points.size(); ++k) {
      const Vector2d px = vision::project(lens, camera_T_target * points[k]);
      s.image_points.push_back(px + 0.07 * Vector2d(gauss(rng), gauss(rng)));
      s.object_indices.push_back(static_cast<int>(k));
    }
    const Vector3d w = degToRad(0.02) * Vector3d(gauss(rng), gauss(rng), gauss(rng));
    const Vector3d t = 0.1 * Vector3d(gauss(rng), gauss(rng), gauss(rng));
    s.base_T_flange = r.base_T_camera * camera_T_target * r.flange_T_target.inverse() *
                      makeTransform(geometry::fromRotationVector(w), t);
    samples.push_back(std::move(s));
  }
  return samples;
}

// 1 sigma of the solved camera position along its optical axis, and the actual error there.
std::pair<double, double> depthUncertainty(const PlanRequest& r,
                                           const std::vector<Transform>& views) {
  Options options;
  options.intrinsics_mode = IntrinsicsMode::kRefine;  // datasheet values: depth trades against fx
  options.initial_intrinsics = r.camera;
  const Result result =
      calibrate(vision::objectPoints(r.target), samplesFor(r, views, 11), options);
  EXPECT_EQ(result.status, Status::kSuccess) << result.message;
  const LabelledCovariance& c = result.camera_covariance;
  EXPECT_TRUE(c.available);
  const Eigen::Matrix3d sd = c.sigma.head<3>().asDiagonal();
  const Eigen::Matrix3d cov = sd * c.correlation.topLeftCorner<3, 3>() * sd;
  const Vector3d axis = r.base_T_camera.linear().col(2);
  const double error =
      (result.robot_T_camera.translation() - r.base_T_camera.translation()).dot(axis);
  return {std::sqrt(axis.dot(cov * axis)), std::abs(error)};
}

TEST(PosePlan, PlannedDepthSpreadPinsTheCameraDepthWithRefinedIntrinsics) {
  // The research report's 14.1 mm was along depth. The same kind of views with every board moved
  // along its line of sight to the mean depth (where it still fits) is the comparison.
  PlanRequest r = cellRequest();
  r.count = 60;
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  double mean = 0;
  for (const auto& p : plan.poses) mean += p.depth_mm / static_cast<double>(plan.poses.size());
  std::vector<Transform> planned;
  std::vector<Transform> flat;
  const auto points = vision::objectPoints(r.target);
  const Vector3d centre = 0.5 * (points.front() + points.back());
  for (const auto& p : plan.poses) {
    if (planned.size() < 30) planned.push_back(p.camera_T_target);
    const Vector3d c = p.camera_T_target * centre;
    Transform moved = p.camera_T_target;
    moved.translation() += c * (mean / c.z() - 1.0);
    bool inside = true;
    for (const Vector3d& point : points) {
      const Vector2d px = vision::project(r.camera, moved * point);
      inside = inside && px.x() > 20 && px.y() > 20 && px.x() < 1900 && px.y() < 1180;
    }
    if (inside && flat.size() < 30) flat.push_back(moved);
  }
  ASSERT_EQ(flat.size(), 30u);
  const auto [planned_sigma, planned_error] = depthUncertainty(r, planned);
  const auto [flat_sigma, flat_error] = depthUncertainty(r, flat);
  std::printf(
      "camera depth, refined intrinsics: planned 1 sigma %.3f mm (error %.3f), all at "
      "%.0f mm 1 sigma %.3f mm (error %.3f)\n",
      planned_sigma, planned_error, mean, flat_sigma, flat_error);
  EXPECT_LT(planned_sigma, 0.5 * flat_sigma);
  EXPECT_LT(planned_error, 4 * planned_sigma + 0.05);
}

// suggestOrder's distance as pose_plan.hpp documents it, computed here independently.
double novelty(const PlannedPose& c, const std::vector<Transform>& captured, double w_depth,
               double w_rot, const Vector3d* axis, double depth_scale,
               const std::vector<double>& captured_depth) {
  double best = 1e300;
  for (std::size_t k = 0; k < captured.size(); ++k) {
    Vector3d w =
        geometry::rotationVector(c.base_T_flange.linear() * captured[k].linear().transpose());
    if (axis) w -= w.dot(*axis) * *axis;
    const double dz = (c.depth_mm - captured_depth[k]) / depth_scale;
    const double dr = radToDeg(w.norm()) / 20;
    best = std::min(best, w_depth * dz * dz + w_rot * dr * dr);
  }
  return best;
}

bool isPermutation(std::vector<std::size_t> order, std::size_t n) {
  std::sort(order.begin(), order.end());
  for (std::size_t i = 0; i < order.size(); ++i) {
    if (order[i] != i) return false;
  }
  return order.size() == n;
}

struct Split {
  std::vector<PlannedPose> candidates;
  std::vector<Transform> captured;
  std::vector<double> captured_depth;
  double depth_scale = 50;
};

// The plan's middle-depth third as captured; all of the plan as candidates.
Split middleCaptured(const Plan& plan) {
  Split s;
  s.candidates = plan.poses;
  std::vector<double> depths;
  for (const auto& p : plan.poses) depths.push_back(p.depth_mm);
  std::sort(depths.begin(), depths.end());
  const double a = depths[depths.size() / 3];
  const double b = depths[2 * depths.size() / 3];
  for (const auto& p : plan.poses) {
    if (p.depth_mm < a || p.depth_mm > b) continue;
    s.captured.push_back(p.base_T_flange);
    s.captured_depth.push_back(p.depth_mm);
  }
  s.depth_scale = std::max(50.0, 0.25 * (depths.back() - depths.front()));
  return s;
}

TEST(SuggestOrder, WithoutCovarianceTakesTheFarthestInDepthAndRotation) {
  const PlanRequest r = cellRequest();
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  // Nothing captured: the squarest view first, every candidate once.
  const auto fresh = suggestOrder(plan.poses, {}, r.base_T_camera, std::nullopt);
  ASSERT_TRUE(isPermutation(fresh, plan.poses.size()));
  for (const auto& p : plan.poses) EXPECT_LE(plan.poses[fresh[0]].tilt_deg, p.tilt_deg + 0.05);

  const Split s = middleCaptured(plan);
  const auto order = suggestOrder(s.candidates, s.captured, r.base_T_camera, std::nullopt);
  ASSERT_TRUE(isPermutation(order, s.candidates.size()));
  const auto score = [&](std::size_t i) {
    return novelty(s.candidates[i], s.captured, 1, 1, nullptr, s.depth_scale, s.captured_depth);
  };
  for (std::size_t i = 0; i < s.candidates.size(); ++i) {
    EXPECT_LE(score(i), score(order[0]) * (1 + 1e-9) + 1e-9);
  }
  // The captured poses themselves come last: they add nothing.
  for (std::size_t k = s.candidates.size() - s.captured.size(); k < order.size(); ++k) {
    EXPECT_LT(score(order[k]), 1e-9) << "position " << k;
  }
}

LabelledCovariance covarianceWith(int axis, double sigma) {
  LabelledCovariance c;
  c.available = true;
  c.transform = "base_T_camera";
  c.frame = "base";
  c.sigma << 0.05, 0.05, 0.05, 0.002, 0.002, 0.002;
  c.sigma(axis) = sigma;
  return c;
}

TEST(SuggestOrder, AWeakDepthAsksForTheExtremeDepthsFirst) {
  const PlanRequest r = cellRequest();
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  const Split s = middleCaptured(plan);
  // The camera looks along base -z (8 deg off): a large tz is a weak depth.
  const auto order =
      suggestOrder(s.candidates, s.captured, r.base_T_camera, covarianceWith(2, 3.0));
  ASSERT_TRUE(isPermutation(order, s.candidates.size()));
  const auto [lo, hi] = std::minmax_element(
      s.candidates.begin(), s.candidates.end(),
      [](const PlannedPose& a, const PlannedPose& b) { return a.depth_mm < b.depth_mm; });
  const std::vector<std::size_t> first = {order[0], order[1]};
  const auto index = [&](auto it) { return static_cast<std::size_t>(it - s.candidates.begin()); };
  EXPECT_TRUE(std::count(first.begin(), first.end(), index(lo)) == 1 &&
              std::count(first.begin(), first.end(), index(hi)) == 1)
      << "first " << s.candidates[order[0]].depth_mm << ", " << s.candidates[order[1]].depth_mm
      << " mm; extremes " << lo->depth_mm << ", " << hi->depth_mm;
}

TEST(SuggestOrder, AWeakRotationAsksForMotionAboutTheOtherAxes) {
  const PlanRequest r = cellRequest();
  const Plan plan = planPoses(r);
  ASSERT_TRUE(plan.ok) << plan.message;
  // Captured: one pose and two more turned only about base x (about its flange origin).
  const Transform& base_T_flange = plan.poses[0].base_T_flange;
  std::vector<Transform> captured;
  std::vector<double> depth;
  for (double deg : {0.0, 20.0, -20.0}) {
    Transform t = base_T_flange;
    t.linear() = rotX(degToRad(deg)) * base_T_flange.linear();
    captured.push_back(t);
    depth.push_back(0);  // unused: a weak rotation gives depth no weight
  }
  const auto order = suggestOrder(plan.poses, captured, r.base_T_camera, covarianceWith(3, 0.5));
  ASSERT_TRUE(isPermutation(order, plan.poses.size()));
  const Vector3d x = Vector3d::UnitX();
  const auto score = [&](std::size_t i) {
    return novelty(plan.poses[i], captured, 0, 1, &x, 1, depth);
  };
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    EXPECT_LE(score(i), score(order[0]) * (1 + 1e-9) + 1e-9);
  }
  EXPECT_GT(std::sqrt(score(order[0])) * 20, 20.0);  // over 20 deg about axes other than x
}

}  // namespace
}  // namespace pickcell::calibration
