// The detector against ground truth: rendered boards (sim::renderTarget) with known poses, and
// the real ViSP images. Accuracy is measured against the centroid of the true disk image (a
// polygon of projected boundary points), the quantity a centroid can measure.
#include <gtest/gtest.h>

#include <map>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "sim/synth_cell.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/detector_internal.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
using namespace pickcell::sim;  // the renderer draws the test images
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
using testing::fullHdCamera;
using testing::smallCamera;

TargetSpec grid(TargetType type, int rows, int cols, double spacing, double diameter) {
  return testing::makeGrid(type, rows, cols, spacing, diameter);
}

Vector3d boardCentre(const TargetSpec& t) {
  const auto pts = objectPoints(t);
  Vector3d c = Vector3d::Zero();
  for (const auto& p : pts) c += p;
  return c / static_cast<double>(pts.size());
}

// Board centre on the optical axis at `distance_mm`, rotated in the image plane by `roll_deg`
// (board x axis at about that angle from image right), tilted by `tilt_deg` about an axis in the
// board plane.
Transform viewOf(const TargetSpec& t, double distance_mm, double roll_deg, double tilt_deg,
                 double tilt_axis_deg = 30.0) {
  const geometry::Matrix3 tilt =
      rotZ(degToRad(tilt_axis_deg)) * rotX(degToRad(tilt_deg)) * rotZ(-degToRad(tilt_axis_deg));
  return makeTransform(rotZ(degToRad(roll_deg)) * tilt, Vector3d(4.0, -3.0, distance_mm)) *
         makeTransform(geometry::Matrix3::Identity(), -boardCentre(t));
}

// Centroid of the true image of circle `centre` (radius r, in the board plane): a polygon of
// projected boundary points.
Vector2d trueDiskCentroid(const CameraIntrinsics& camera, const Transform& camera_T_target,
                          const Vector3d& centre, double r) {
  constexpr int kN = 720;
  std::vector<Vector2d> poly;
  for (int k = 0; k < kN; ++k) {
    const double a = 2.0 * geometry::kPi * k / kN;
    poly.push_back(project(
        camera, camera_T_target * (centre + Vector3d(r * std::cos(a), r * std::sin(a), 0))));
  }
  double area = 0;
  Vector2d c = Vector2d::Zero();
  for (int k = 0; k < kN; ++k) {
    const Vector2d& p = poly[static_cast<std::size_t>(k)];
    const Vector2d& q = poly[static_cast<std::size_t>((k + 1) % kN)];
    const double cross = p.x() * q.y() - q.x() * p.y();
    area += cross;
    c += (p + q) * cross;
  }
  return c / (3.0 * area);
}

struct ErrorStats {
  double rms = 0;
  double max = 0;
  int n = 0;
  void add(double e) {
    rms += e * e;
    max = std::max(max, e);
    ++n;
  }
  double finalRms() const { return n > 0 ? std::sqrt(rms / n) : 0.0; }
};

// Distances of a detection to the true disk centroids, accumulated into `stats`.
void accumulateCentroidErrors(const Detection& d, const CameraIntrinsics& camera,
                              const TargetSpec& t, const Transform& pose, ErrorStats* stats) {
  const auto obj = objectPoints(t);
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    const Vector3d& p = obj[static_cast<std::size_t>(d.object_indices[k])];
    stats->add((d.image_points[k] - trueDiskCentroid(camera, pose, p, t.diameter_mm / 2)).norm());
  }
}

RenderOptions standardOptions() {
  RenderOptions o;
  o.blur_sigma_px = 0.6;
  o.noise_sigma = 2.0;
  return o;
}

TEST(Detector, CircleCentresSubPixelAt1mFullHd) {
  const CameraIntrinsics camera = fullHdCamera();
  const PixelRayGrid rays(camera);
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 11, 4, 20.0, 12.0);
  std::mt19937_64 rng(7);
  ErrorStats none;
  ErrorStats centroid;
  ErrorStats ellipse;
  const struct { double roll, tilt; } views[] = {{3.0, 30.0}, {-8.0, 15.0}, {10.0, 40.0}};
  double detect_ms = 0;
  for (const auto& v : views) {
    const Transform pose = viewOf(t, 1000.0, v.roll, v.tilt);
    const cv::Mat image = renderTarget(rays, t, pose, standardOptions(), rng);
    DetectorOptions options;
    options.refinement = CentreRefinement::kNone;
    accumulateCentroidErrors(detectTarget(image, t, options), camera, t, pose, &none);
    options.refinement = CentreRefinement::kCentroid;
    accumulateCentroidErrors(detectTarget(image, t, options), camera, t, pose, &centroid);
    const auto start = std::chrono::steady_clock::now();
    const Detection d = detectTarget(image, t);  // default: ellipse fit
    detect_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(d.found) << d.failure;
    accumulateCentroidErrors(d, camera, t, pose, &ellipse);
  }
  std::printf(
      "[ report ] circle centres at 1 m (29 px circles, blur 0.6, noise 2), px vs true "
      "disk centroid, %d points:\n"
      "[ report ]   blob detector only  rms %.4f max %.4f\n"
      "[ report ]   grey-level centroid rms %.4f max %.4f\n"
      "[ report ]   edge ellipse fit    rms %.4f max %.4f\n"
      "[ report ]   detection time %.0f ms per 1920x1200 image (one run, not a benchmark)\n",
      centroid.n, none.finalRms(), none.max, centroid.finalRms(), centroid.max, ellipse.finalRms(),
      ellipse.max, detect_ms / 3);
  EXPECT_EQ(ellipse.n, 3 * t.pointCount());
  EXPECT_EQ(centroid.n, 3 * t.pointCount());
  EXPECT_LT(ellipse.finalRms(), 0.03);
  EXPECT_LT(ellipse.max, 0.1);
  EXPECT_LT(centroid.finalRms(), 0.03);
  // The refinement must be a real improvement over the blob detector.
  EXPECT_LT(ellipse.finalRms(), 0.5 * none.finalRms());
}

TEST(Detector, SmallCirclesStillSubPixel) {
  // About 10 px circles: 12 mm at 1.5 m with fx 1250.
  CameraIntrinsics camera = smallCamera();
  camera.fx = camera.fy = 1250.0;
  const PixelRayGrid rays(camera);
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 7, 4, 20.0, 12.0);
  std::mt19937_64 rng(11);
  ErrorStats none;
  ErrorStats centroid;
  ErrorStats ellipse;
  for (const double roll : {2.0, -12.0}) {
    const Transform pose = viewOf(t, 1500.0, roll, 25.0);
    const cv::Mat image = renderTarget(rays, t, pose, standardOptions(), rng);
    DetectorOptions options;
    options.refinement = CentreRefinement::kNone;
    accumulateCentroidErrors(detectTarget(image, t, options), camera, t, pose, &none);
    options.refinement = CentreRefinement::kCentroid;
    accumulateCentroidErrors(detectTarget(image, t, options), camera, t, pose, &centroid);
    const Detection d = detectTarget(image, t);  // default: ellipse fit
    ASSERT_TRUE(d.found) << d.failure;
    accumulateCentroidErrors(d, camera, t, pose, &ellipse);
  }
  std::printf(
      "[ report ] 10 px circles (blur 0.6, noise 2), px vs true disk centroid:\n"
      "[ report ]   blob detector only  rms %.4f max %.4f\n"
      "[ report ]   grey-level centroid rms %.4f max %.4f\n"
      "[ report ]   edge ellipse fit    rms %.4f max %.4f\n",
      none.finalRms(), none.max, centroid.finalRms(), centroid.max, ellipse.finalRms(),
      ellipse.max);
  EXPECT_LT(ellipse.finalRms(), 0.05);
  EXPECT_LT(centroid.finalRms(), 0.05);
}

// The largest distance between the points of two detections of the same image, by object index.
double largestDifference(const Detection& a, const Detection& b) {
  EXPECT_EQ(a.image_points.size(), b.image_points.size());
  std::vector<Vector2d> by_index(a.image_points.size(), Vector2d::Constant(1e9));
  for (std::size_t k = 0; k < a.image_points.size(); ++k) {
    by_index[static_cast<std::size_t>(a.object_indices[k])] = a.image_points[k];
  }
  double worst = 0;
  for (std::size_t k = 0; k < b.image_points.size(); ++k) {
    worst = std::max(
        worst,
        (by_index[static_cast<std::size_t>(b.object_indices[k])] - b.image_points[k]).norm());
  }
  return worst;
}

TEST(Detector, PyramidSearchGivesTheFullResolutionCentres) {
  // Frames of the default synthetic cell (1920 x 1200, 29 px circles). Samples 38, 49, 127 and
  // 161 are steep views where the full-resolution blob detector reports some circles twice
  // (66-76 candidates for 63), which made the grid search fail before duplicates were dropped.
  const sim::SyntheticCell cell = sim::generateCell(sim::SceneConfig{});
  const sim::CellRenderer renderer(cell);
  const TargetSpec& t = cell.config.target;
  DetectorOptions full_only;
  full_only.pyramid_levels = 0;
  for (const int i : {0, 38, 49, 77, 127, 161}) {
    const sim::SyntheticSample& sample = cell.calibration[static_cast<std::size_t>(i)];
    const cv::Mat image = renderer.render(sample);
    const Detection d = detectTarget(image, t);
    ASSERT_TRUE(d.found) << "sample " << i << ": " << d.failure;
    ASSERT_EQ(d.image_points.size(), static_cast<std::size_t>(t.pointCount()));
    EXPECT_EQ(d.search_level, 2) << "sample " << i << ": found on 480 x 300";
    // The order: every point near the projection of its own circle's centre (the disk centroid
    // differs from it by a few hundredths of a pixel; neighbours are ~40 px apart).
    ErrorStats e;
    accumulateCentroidErrors(d, cell.config.true_camera, t, sample.camera_T_target, &e);
    EXPECT_LT(e.max, 0.06) << "sample " << i;
    const std::vector<Vector2d> truth = cell.trueImagePoints(sample);
    for (std::size_t k = 0; k < d.image_points.size(); ++k) {
      ASSERT_LT((d.image_points[k] - truth[static_cast<std::size_t>(d.object_indices[k])]).norm(),
                0.2)
          << "sample " << i << " point " << k;
    }
    const Detection full = detectTarget(image, t, full_only);
    ASSERT_TRUE(full.found) << "sample " << i << ", full resolution only: " << full.failure;
    EXPECT_EQ(full.search_level, 0);
    // Refined on the same full-resolution pixels: the same centres.
    EXPECT_LT(largestDifference(d, full), 0.005) << "sample " << i;
  }
}

TEST(Detector, SmallCirclesOnAFullHdImageAreFoundOnFinerLevels) {
  // 12 mm circles at 3 m and 4.5 m with fx 2400: ~9.6 and ~6.4 px across, 2.4 and 1.6 px on the
  // coarsest level searched first.
  const CameraIntrinsics camera = fullHdCamera();
  const PixelRayGrid rays(camera);
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 9, 7, 20.0, 12.0);
  std::mt19937_64 rng(13);
  DetectorOptions full_only;
  full_only.pyramid_levels = 0;
  for (const double distance : {3000.0, 4500.0}) {
    const Transform pose = viewOf(t, distance, 7.0, 25.0);
    const cv::Mat image = renderTarget(rays, t, pose, standardOptions(), rng);
    const Detection d = detectTarget(image, t);
    ASSERT_TRUE(d.found) << distance << " mm: " << d.failure;
    ErrorStats e;
    accumulateCentroidErrors(d, camera, t, pose, &e);
    std::printf(
        "[ report ] %.0f px circles on 1920x1200: found on level %d, rms %.4f max %.4f px\n",
        12.0 * camera.fx / distance, d.search_level, e.finalRms(), e.max);
    // 6 px circles are 1.6 px across on the coarsest level (480 x 300): too small there.
    if (distance > 4000) {
      EXPECT_LT(d.search_level, 2);
    }
    EXPECT_LT(e.finalRms(), 0.05) << distance;
    EXPECT_LT(e.max, 0.15) << distance;
    const Detection full = detectTarget(image, t, full_only);
    ASSERT_TRUE(full.found) << full.failure;
    EXPECT_LT(largestDifference(d, full), 0.005) << distance;
  }
}

TEST(Detector, PerspectiveBiasOfTheDiskCentroid) {
  // The detector measures the disk image's centroid; a solver projecting circle centres sees this
  // difference as a systematic error. Its size at 1 m, 30 degrees tilt, 12 mm circles:
  const CameraIntrinsics camera = fullHdCamera();
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 11, 4, 20.0, 12.0);
  const Transform pose = viewOf(t, 1000.0, 0.0, 30.0, 0.0);
  ErrorStats bias;
  for (const auto& p : objectPoints(t)) {
    bias.add((trueDiskCentroid(camera, pose, p, 6.0) - project(camera, pose * p)).norm());
  }
  std::printf(
      "[ report ] disk-centroid vs projected-centre bias at 1 m, 30 deg tilt, 12 mm "
      "circles, fx 2400: rms %.4f px, max %.4f px\n",
      bias.finalRms(), bias.max);
  // Second order in r / Z: a few hundredths of a pixel, i.e. comparable to the detector's noise.
  EXPECT_GT(bias.max, 0.005);
  EXPECT_LT(bias.max, 0.2);
}

TEST(Detector, LightOnDarkCircles) {
  const CameraIntrinsics camera = smallCamera();
  const PixelRayGrid rays(camera);
  for (const auto type : {TargetType::kCirclesAsymmetric, TargetType::kCirclesSymmetric}) {
    const TargetSpec t = grid(type, 5, 4, 20.0, 10.0);
    RenderOptions o = standardOptions();
    o.light_on_dark = true;
    std::mt19937_64 rng(3);
    const Transform pose = viewOf(t, 600.0, 5.0, 20.0);
    const Detection d = detectTarget(renderTarget(rays, t, pose, o, rng), t);
    ASSERT_TRUE(d.found) << targetTypeName(type) << ": " << d.failure;
    ErrorStats e;
    accumulateCentroidErrors(d, camera, t, pose, &e);
    EXPECT_LT(e.max, 0.1) << targetTypeName(type);
  }
}

// --- Point order --------------------------------------------------------------------------------

// The labellings of the grid that a rotation of the layout produces (index maps object index ->
// object index that lands in that slot). The detector must return one of these, the one whose
// board x axis points closest to image right, or reject.
std::vector<std::vector<int>> rotationLabellings(const TargetSpec& t) {
  const int rows = t.rows;
  const int cols = t.cols;
  auto make = [&](auto f) {
    std::vector<int> m(static_cast<std::size_t>(rows * cols));
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) m[static_cast<std::size_t>(i * cols + j)] = f(i, j);
    }
    return m;
  };
  const auto identity = make([&](int i, int j) { return i * cols + j; });
  const auto rot180 = make([&](int i, int j) { return (rows - 1 - i) * cols + (cols - 1 - j); });
  // Square colours tell a chessboard with rows + cols odd from its 180-degree rotation.
  if (t.type == TargetType::kChessboard && (rows + cols) % 2 == 1) return {identity};
  if (t.type == TargetType::kCirclesAsymmetric) {
    if (rows % 2 == 1) return {identity};
    return {identity, rot180};
  }
  if (rows != cols) return {identity, rot180};
  const auto rot90 = make([&](int i, int j) { return j * cols + (cols - 1 - i); });
  const auto rot270 = make([&](int i, int j) { return (rows - 1 - j) * cols + i; });
  return {identity, rot90, rot180, rot270};
}

struct OrderOutcome {
  int correct = 0;
  int rejected = 0;
  int wrong = 0;
};

// Renders `t` at roll angles 0..345 and checks every detection against the rule.
OrderOutcome sweepRoll(const TargetSpec& t, double tilt_deg, bool light_on_dark = false,
                       int step_deg = 15) {
  const CameraIntrinsics camera = smallCamera();
  const PixelRayGrid rays(camera);
  const auto obj = objectPoints(t);
  const auto labellings = rotationLabellings(t);
  const double tie_deg = 180.0 / static_cast<double>(labellings.size());
  OrderOutcome out;
  std::mt19937_64 rng(5);
  RenderOptions o = standardOptions();
  o.light_on_dark = light_on_dark;
  for (int roll = 0; roll < 360; roll += step_deg) {
    // Off the round angles so that ties are not hit exactly.
    const double roll_deg = roll + 4.0;
    const Transform pose = viewOf(t, 650.0, roll_deg, tilt_deg);
    std::vector<Vector2d> truth;
    for (const auto& p : obj) truth.push_back(project(camera, pose * p));
    // Which labelling the rule should pick: x axis (first to last column) closest to image right.
    double best_angle = 1e9;
    std::size_t expected = 0;
    for (std::size_t l = 0; l < labellings.size(); ++l) {
      Vector2d first = Vector2d::Zero();
      Vector2d last = Vector2d::Zero();
      for (int i = 0; i < t.rows; ++i) {
        first +=
            truth[static_cast<std::size_t>(labellings[l][static_cast<std::size_t>(i * t.cols)])];
        last += truth[static_cast<std::size_t>(
            labellings[l][static_cast<std::size_t>(i * t.cols + t.cols - 1)])];
      }
      const Vector2d axis = last - first;
      const double angle = radToDeg(std::atan2(axis.y(), axis.x()));
      if (std::abs(angle) < best_angle) {
        best_angle = std::abs(angle);
        expected = l;
      }
    }
    const Detection d = detectTarget(renderTarget(rays, t, pose, o, rng), t);
    if (!d.found) {
      ++out.rejected;
      EXPECT_NE(d.failure.find("ambiguous point order"), std::string::npos)
          << "roll " << roll_deg << ": " << d.failure;
      // Only near a tie may the detector refuse (5 degrees of slack for the axis estimate).
      EXPECT_GT(best_angle, tie_deg - 20.0 - 5.0) << targetTypeName(t.type) << " roll " << roll_deg;
      continue;
    }
    double worst = 0;
    for (std::size_t k = 0; k < d.image_points.size(); ++k) {
      const int slot = d.object_indices[k];
      const int source = labellings[expected][static_cast<std::size_t>(slot)];
      worst = std::max(worst, (d.image_points[k] - truth[static_cast<std::size_t>(source)]).norm());
    }
    if (worst < 0.5) {
      ++out.correct;
    } else {
      ++out.wrong;
      ADD_FAILURE() << targetTypeName(t.type) << " " << t.rows << "x" << t.cols << " roll "
                    << roll_deg << ": wrong order (worst " << worst << " px)";
    }
  }
  std::printf("[ report ] order sweep %s %d x %d tilt %.0f: %d correct, %d rejected, %d wrong\n",
              std::string(targetTypeName(t.type)).c_str(), t.rows, t.cols, tilt_deg, out.correct,
              out.rejected, out.wrong);
  return out;
}

TEST(DetectorOrder, AsymmetricOddRowsIsNeverAmbiguous) {
  const auto out = sweepRoll(grid(TargetType::kCirclesAsymmetric, 7, 3, 20.0, 10.0), 25.0);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_EQ(out.rejected, 0);
  EXPECT_EQ(out.correct, 24);
}

TEST(DetectorOrder, AsymmetricEvenRowsHas180DegreeSymmetry) {
  // (Not rows == 2 * cols: for that square lattice box findCirclesGrid often returns labellings
  // that are no homography image of the layout; they are rejected, never passed on.)
  const auto out = sweepRoll(grid(TargetType::kCirclesAsymmetric, 6, 4, 20.0, 10.0), 20.0);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_GE(out.correct, 16);
  EXPECT_GE(out.rejected, 4);  // around 90 and 270 degrees
}

TEST(DetectorOrder, SymmetricGrid) {
  const auto out = sweepRoll(grid(TargetType::kCirclesSymmetric, 4, 6, 20.0, 10.0), 20.0, true);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_GE(out.correct, 16);
  EXPECT_GE(out.rejected, 4);
}

TEST(DetectorOrder, SquareSymmetricGridHas90DegreeSymmetry) {
  const auto out = sweepRoll(grid(TargetType::kCirclesSymmetric, 5, 5, 20.0, 10.0), 15.0);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_GE(out.correct, 8);
}

TEST(DetectorOrder, ChessboardColourSymmetric) {
  // 5 x 7 inner corners: 6 x 8 squares, the same colours after a half turn.
  // Chessboard detection is slower: every 30 degrees.
  const auto out = sweepRoll(grid(TargetType::kChessboard, 5, 7, 20.0, 0.0), 20.0, false, 30);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_GE(out.correct, 8);
}

TEST(DetectorOrder, ChessboardColoursDecide) {
  // 4 x 7 inner corners: 5 x 8 squares; a half turn swaps the colours, so no rotation is
  // ambiguous.
  const auto out = sweepRoll(grid(TargetType::kChessboard, 4, 7, 20.0, 0.0), 20.0, false, 30);
  EXPECT_EQ(out.wrong, 0);
  EXPECT_EQ(out.correct, 12);
  // Inverted print: the board margin tells the polarity.
  const auto inverted = sweepRoll(grid(TargetType::kChessboard, 4, 7, 20.0, 0.0), 20.0, true, 60);
  EXPECT_EQ(inverted.wrong, 0);
  EXPECT_EQ(inverted.correct, 6);
}

TEST(DetectorOrder, MirroredAndRotatedLabellingsAreCanonicalised) {
  // Feed the order rule every symmetry of a labelling directly (what findCirclesGrid may return).
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 5, 4, 20.0, 10.0);
  const CameraIntrinsics camera = smallCamera();
  const Transform pose = viewOf(t, 600.0, 10.0, 20.0);
  std::vector<Vector2d> truth;
  for (const auto& p : objectPoints(t)) truth.push_back(project(camera, pose * p));
  std::vector<Vector2d> mirrored(truth.size());
  for (int i = 0; i < t.rows; ++i) {
    for (int j = 0; j < t.cols; ++j) {
      mirrored[static_cast<std::size_t>(i * t.cols + j)] =
          truth[static_cast<std::size_t>((t.rows - 1 - i) * t.cols + j)];
    }
  }
  for (const auto* input : {&truth, &mirrored}) {
    const auto out = internal::canonicalGridOrder(*input, t, 20.0);
    ASSERT_TRUE(out.ok) << out.failure;
    for (std::size_t k = 0; k < truth.size(); ++k)
      EXPECT_NEAR((out.points[k] - truth[k]).norm(), 0, 1e-9);
  }
  // A shuffled set is no labelling of the layout.
  std::vector<Vector2d> shuffled = truth;
  std::swap(shuffled[0], shuffled[7]);
  const auto bad = internal::canonicalGridOrder(shuffled, t, 20.0);
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.failure.find("do not form"), std::string::npos) << bad.failure;
}

// --- Failures -----------------------------------------------------------------------------------

TEST(Detector, FailuresSaySpecificallyWhy) {
  const TargetSpec t = grid(TargetType::kCirclesAsymmetric, 7, 3, 20.0, 10.0);
  const Detection blank = detectTarget(cv::Mat(480, 640, CV_8U, cv::Scalar(128)), t);
  EXPECT_FALSE(blank.found);
  EXPECT_EQ(blank.failure.rfind("target not found", 0), 0u) << blank.failure;
  // Both polarities were searched, and the message says so.
  EXPECT_NE(blank.failure.find("dark circles: 0 circle candidates"), std::string::npos)
      << blank.failure;
  EXPECT_NE(blank.failure.find("light circles: 0 circle candidates"), std::string::npos)
      << blank.failure;
  const Detection colour = detectTarget(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)), t);
  EXPECT_FALSE(colour.found);
  EXPECT_NE(colour.failure.find("8-bit single-channel"), std::string::npos);
  // A board with fewer circles than the target expects.
  const CameraIntrinsics camera = smallCamera();
  const TargetSpec smaller = grid(TargetType::kCirclesAsymmetric, 5, 3, 20.0, 10.0);
  std::mt19937_64 rng(1);
  const cv::Mat image =
      renderTarget(camera, smaller, viewOf(smaller, 600, 0, 10), standardOptions(), rng);
  const Detection partial = detectTarget(image, t);
  EXPECT_FALSE(partial.found);
  EXPECT_NE(partial.failure.find("15 circle candidates"), std::string::npos) << partial.failure;
  const Detection chess = detectTarget(image, grid(TargetType::kChessboard, 6, 9, 20, 0));
  EXPECT_FALSE(chess.found);
  EXPECT_NE(chess.failure.find("9 x 6 chessboard"), std::string::npos) << chess.failure;
}

// --- Real images (ViSP's Franka data) -----------------------------------------------------------

std::string vispImage(const std::string& folder, int n) {
  return std::string(PICKCELL_DATA_DIR) + "/visp/" + folder + "/franka_image-" + std::to_string(n) +
         ".png";
}

TEST(DetectorReal, ChessboardEyeInHand) {
  const TargetSpec t = grid(TargetType::kChessboard, 6, 9, 23.6, 0.0);
  int found = 0;
  for (int n = 1; n <= 8; ++n) {
    const cv::Mat image = cv::imread(vispImage("data-eye-in-hand", n), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(image.empty()) << vispImage("data-eye-in-hand", n);
    const Detection d = detectTarget(image, t);
    if (!d.found) {
      std::printf("[ report ] eye-in-hand image %d: %s\n", n, d.failure.c_str());
      EXPECT_NE(d.failure.find("ambiguous"), std::string::npos) << d.failure;
      continue;
    }
    ++found;
    // A corner that is no clean junction may be left out (detector_junctions.cpp), never more.
    ASSERT_GE(d.image_points.size(), 50u) << "image " << n;
    if (d.image_points.size() < 54u) {
      std::printf("[ report ] eye-in-hand image %d: %zu of 54 corners kept\n", n,
                  d.image_points.size());
    }
    std::map<int, Vector2d> by_index;
    for (std::size_t k = 0; k < d.image_points.size(); ++k) {
      by_index[d.object_indices[k]] = d.image_points[k];
    }
    const auto corner = [&](int i) {
      const auto it = by_index.find(i);
      return it != by_index.end() ? it->second : Vector2d(by_index.begin()->second);
    };
    // Right-handed as seen: the y axis is 90 degrees clockwise (image v down) from the x axis.
    const Vector2d axis = corner(8) - corner(0);
    const Vector2d yaxis = corner(45) - corner(0);
    EXPECT_GT(axis.x() * yaxis.y() - axis.y() * yaxis.x(), 0) << "image " << n;
  }
  std::printf("[ report ] eye-in-hand chessboard: found in %d of 8 images\n", found);
  // 9 x 6 inner corners: the square colours fix the order at any rotation.
  EXPECT_EQ(found, 8);
}

TargetSpec franka_tag(int id) {
  TargetSpec t;
  t.type = TargetType::kAprilTag;
  t.family = "36h11";
  AprilTagSpec tag;
  tag.id = id;
  tag.size_mm = 48.0;
  t.tags = {tag};
  return t;
}

TEST(DetectorReal, AprilTagEyeToHand) {
  // The dataset's tag is id 10 of family 36h11.
  for (int n = 1; n <= 8; ++n) {
    const cv::Mat image = cv::imread(vispImage("data-eye-to-hand", n), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(image.empty());
    const Detection d = detectTarget(image, franka_tag(10));
    ASSERT_TRUE(d.found) << "image " << n << ": " << d.failure;
    ASSERT_EQ(d.image_points.size(), 4u);
    EXPECT_EQ(d.object_indices, (std::vector<int>{0, 1, 2, 3}));
    // Counter-clockwise as seen in the image (v down): negative shoelace area.
    double area = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const Vector2d& p = d.image_points[k];
      const Vector2d& q = d.image_points[(k + 1) % 4];
      area += p.x() * q.y() - q.x() * p.y();
    }
    EXPECT_LT(area, 0) << "image " << n;
  }
  const cv::Mat image = cv::imread(vispImage("data-eye-to-hand", 1), cv::IMREAD_GRAYSCALE);
  const Detection other = detectTarget(image, franka_tag(3));
  EXPECT_FALSE(other.found);
  EXPECT_NE(other.failure.find("detected ids: 10"), std::string::npos) << other.failure;
  TargetSpec bad_family = franka_tag(10);
  bad_family.family = "37h12";
  EXPECT_NE(detectTarget(image, bad_family).failure.find("unknown AprilTag family"),
            std::string::npos);
}

// A grid of tags seen in part (here: only one of three listed tags is in the image) is used as
// it is: each tag's corners keep their place in the grid's object points.
TEST(DetectorReal, AprilTagGridSeenInPartKeepsEachCornersIdentity) {
  const cv::Mat image = cv::imread(vispImage("data-eye-to-hand", 1), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  TargetSpec grid = franka_tag(3);
  for (const int id : {10, 11}) {
    AprilTagSpec tag = grid.tags.front();
    tag.id = id;
    tag.board_T_tag.translation() = geometry::Vector3(60.0 * id, 0.0, 0.0);
    grid.tags.push_back(tag);
  }
  const Detection alone = detectTarget(image, franka_tag(10));
  const Detection d = detectTarget(image, grid);
  ASSERT_TRUE(d.found) << d.failure;
  EXPECT_EQ(d.object_indices, (std::vector<int>{4, 5, 6, 7}));  // the second tag's corners
  ASSERT_EQ(d.image_points.size(), alone.image_points.size());
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    EXPECT_LT((d.image_points[k] - alone.image_points[k]).norm(), 1e-9);
  }
  const std::vector<Vector3d> points = objectPoints(grid);
  ASSERT_EQ(points.size(), 12u);
  EXPECT_NEAR(points[4].x() - points[0].x(), 60.0 * 10, 1e-9);  // tag 3 at the origin
}

}  // namespace
}  // namespace pickcell::vision
