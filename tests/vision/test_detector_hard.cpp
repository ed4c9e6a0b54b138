// Hard images, rendered: light-on-dark circle grids at small scale, strong barrel and pincushion
// distortion with the board filling the frame off-centre, low contrast, noise and blur. Wherever
// OpenCV's own detectors (cv::findCirclesGrid; cv::findChessboardCornersSB or the older
// cv::findChessboardCorners) find the board,
// pickcell must find it too, with every point within 0.5 px of the truth (so in the right order).
// The detection rates of both are printed for the README. And a corrupted layout must still be
// refused, however distorted the lens.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "geometry/transform.hpp"
#include "hard_cases.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/detector_internal.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using namespace hard_cases;  // NOLINT(google-build-using-namespace): the suite's own helpers

TEST(DetectorHard, LightOnDarkCircleGridsAtSmallScale) {
  // The board spans about a quarter of a 1022 x 768 image (circles 10-15 px across).
  Condition c{"light-on-dark, 1/4 of the image", lens(1000.0, -0.05), plain(), {}};
  c.options.light_on_dark = true;
  c.views = {{{-60, 40, 850}, 4, 10, 30},
             {{90, -50, 950}, -12, 30, 100},
             {{10, 70, 1100}, 15, 40, -20},
             {{-120, -80, 900}, -5, 20, 60}};
  Tally total;
  for (const TargetSpec& t : {asymmetric(), symmetric(), packed()}) {
    const Tally tally = runCondition(forTarget(c, t), t, 11);
    EXPECT_EQ(tally.pickcell, tally.views) << targetTypeName(t.type);
    total.opencv += tally.opencv;
  }
  EXPECT_GT(total.opencv, 0);
}

TEST(DetectorHard, FailureSaysWhatEachPolarityGave) {
  // A light-on-dark board with fewer circles than the target: both polarities are searched at
  // every level, and the message gives each one's candidates.
  const TargetSpec smaller = makeGrid(TargetType::kCirclesAsymmetric, 5, 3, 20.0, 10.0);
  const TargetSpec wanted = makeGrid(TargetType::kCirclesAsymmetric, 7, 3, 20.0, 10.0);
  sim::RenderOptions o = plain();
  o.light_on_dark = true;
  std::mt19937_64 rng(5);
  const cv::Mat image = sim::renderTarget(lens(1000.0, -0.05), smaller,
                                          poseAt(smaller, {0, 0, 700}, 5, 15, 30), o, rng);
  const Detection d = detectTarget(image, wanted);
  ASSERT_FALSE(d.found);
  const std::size_t dark = d.failure.find("dark circles: ");
  const std::size_t light = d.failure.find("light circles: ");
  ASSERT_NE(dark, std::string::npos) << d.failure;
  ASSERT_NE(light, std::string::npos) << d.failure;
  EXPECT_NE(d.failure.find("15 circle candidates at full resolution", light), std::string::npos)
      << d.failure;
  EXPECT_NE(d.failure.find("at 1/2 scale", light), std::string::npos) << d.failure;
  // No dark circles at 1/2 scale and too few dark spots on the full image for 21 circles: the
  // full image is not searched for dark ones, and the message says so.
  const std::string dark_part = d.failure.substr(dark, light - dark);
  EXPECT_NE(dark_part.find("finer levels skipped"), std::string::npos) << d.failure;
  EXPECT_EQ(dark_part.find("circle candidates at full resolution"), std::string::npos) << d.failure;
}

// Views that fill most of the frame, off-centre.
std::vector<View> fillingViews(double distance_mm) {
  return {{{25, -15, distance_mm}, 3, 15, 20},
          {{-30, 20, distance_mm * 1.05}, -8, 25, 120},
          {{35, 25, distance_mm * 0.95}, 12, 10, -40}};
}

TEST(DetectorHard, StrongBarrelAndPincushionDistortion) {
  struct Lens {
    const char* name;
    double k1;
    double scale;  // distance factor: a pincushion lens stretches the board's corners outwards
  };
  for (const Lens& l : {Lens{"barrel k1 -0.3, filling the frame", -0.3, 1.0},
                        Lens{"pincushion k1 +0.3, filling the frame", 0.3, 1.25}}) {
    for (const TargetSpec& t :
         {chessboard(), fineChessboard(), asymmetric(), symmetric(), fineCircles()}) {
      // About 80 % of the image width (the chessboards' squares: 275 and 285 mm).
      const double width_mm = t.type == TargetType::kChessboard ? 300.0 : 240.0;
      Condition c{l.name, lens(1100.0, l.k1), plain(), fillingViews(l.scale * width_mm * 1.35)};
      const Tally tally = runCondition(forTarget(c, t), t, 21);
      EXPECT_GT(tally.opencv, 0) << l.name << " " << targetTypeName(t.type);
    }
  }
}

TEST(DetectorHard, LowContrastNoiseAndBlur) {
  sim::RenderOptions low = plain();
  low.background = 95;
  low.board = 150;
  low.feature = 110;  // 40 grey levels from the board
  low.noise_sigma = 2.5;
  sim::RenderOptions rough = plain();
  rough.blur_sigma_px = 1.6;
  rough.noise_sigma = 7.0;
  const std::vector<View> views = {
      {{-20, 10, 600}, 5, 20, 30}, {{40, -30, 700}, -10, 35, 80}, {{-50, -20, 550}, 15, 15, -60}};
  for (const auto& [name, options] :
       {std::pair<const char*, sim::RenderOptions>{"low contrast (40 grey levels)", low},
        std::pair<const char*, sim::RenderOptions>{"blur 1.6 px, noise 7", rough}}) {
    for (const TargetSpec& t : {chessboard(), asymmetric(), symmetric()}) {
      Condition c{name, lens(1000.0, -0.12), options, views};
      const Tally tally = runCondition(forTarget(c, t), t, 31);
      EXPECT_GT(tally.opencv, 0) << name << " " << targetTypeName(t.type);
    }
  }
}

// --- The layout check on distorted images ---------------------------------------------------

std::vector<Vector2d> projected(const CameraIntrinsics& camera, const TargetSpec& t,
                                const Transform& pose) {
  std::vector<Vector2d> out;
  for (const auto& p : objectPoints(t)) out.push_back(project(camera, pose * p));
  return out;
}

// The former layout check: the largest residual of one homography over the whole board, over the
// smallest distance between two points (it refused above 0.25).
double globalResidualRatio(const std::vector<Vector2d>& image, const TargetSpec& t) {
  std::vector<Vector2d> board;
  for (const auto& p : objectPoints(t)) board.push_back(p.head<2>());
  Eigen::Matrix3d h;
  if (!internal::fitHomography(board, image, &h)) return std::numeric_limits<double>::infinity();
  double worst = 0;
  double spacing = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < image.size(); ++k) {
    worst = std::max(worst, ((h * board[k].homogeneous()).hnormalized() - image[k]).norm());
    for (std::size_t m = k + 1; m < image.size(); ++m) {
      spacing = std::min(spacing, (image[m] - image[k]).norm());
    }
  }
  return worst / spacing;
}

TEST(DetectorLayout, DistortedTruthFitsAndCorruptedLayoutsDoNot) {
  double worst_true = 0;
  double best_corrupt = std::numeric_limits<double>::infinity();
  for (const double k1 : {-0.3, 0.2, 0.3}) {
    const CameraIntrinsics camera = lens(1100.0, k1);
    for (const TargetSpec& t :
         {chessboard(), fineChessboard(), asymmetric(), symmetric(), fineCircles()}) {
      const double distance =
          (k1 > 0 ? 1.25 : 1.0) * 1.35 * (t.type == TargetType::kChessboard ? 300.0 : 240.0);
      const Transform pose = poseAt(t, Vector3d(30, -20, distance), rollFor(t, 5.0), 15.0, 20.0);
      const std::vector<Vector2d> truth = projected(camera, t, pose);
      const internal::GridLabelling ok = internal::canonicalGridOrder(truth, t, 20.0);
      ASSERT_TRUE(ok.ok) << "k1 " << k1 << " " << targetTypeName(t.type) << ": " << ok.failure;
      const auto fit = internal::localLayoutFit(truth, objectPoints(t), t.rows, t.cols);
      worst_true = std::max(worst_true, fit.worst_ratio);
      // The former check (one homography, a quarter of the smallest spacing) refused this board.
      if (k1 < 0 && t.rows == fineChessboard().rows) {
        EXPECT_GT(globalResidualRatio(truth, t), 0.25);
      }
      std::printf(
          "[ report ] k1 %+.1f %-18s local fit %.3f of the spacing; one homography over "
          "the board: %.2f of the smallest spacing\n",
          k1, std::string(targetTypeName(t.type)).c_str(), fit.worst_ratio,
          globalResidualRatio(truth, t));
      const int cols = t.cols;
      const auto at = [&](int i, int j) { return static_cast<std::size_t>(i * cols + j); };
      // Two neighbours swapped, in the middle and at a corner of the frame.
      std::vector<std::vector<Vector2d>> corrupt(4, truth);
      std::swap(corrupt[0][at(t.rows / 2, 1)], corrupt[0][at(t.rows / 2, 2)]);
      std::swap(corrupt[1][at(0, 0)], corrupt[1][at(1, 0)]);
      // A row shifted by one column (its last point where the next would be).
      const int r = t.rows / 2;
      for (int j = 0; j + 1 < cols; ++j) corrupt[2][at(r, j)] = truth[at(r, j + 1)];
      corrupt[2][at(r, cols - 1)] = 2.0 * truth[at(r, cols - 1)] - truth[at(r, cols - 2)];
      // Two rows in the wrong order.
      for (int j = 0; j < cols; ++j) std::swap(corrupt[3][at(1, j)], corrupt[3][at(2, j)]);
      // A stray blob taken for a feature: one point 0.4 spacings off, across its row.
      const std::size_t m = at(t.rows / 2, cols / 2);
      const Vector2d along = truth[m + 1] - truth[m];
      corrupt.push_back(truth);
      corrupt[4][m] += 0.4 * Vector2d(-along.y(), along.x());
      for (std::size_t k = 0; k < corrupt.size(); ++k) {
        const internal::GridLabelling bad = internal::canonicalGridOrder(corrupt[k], t, 20.0);
        if ((k == 0 || k == 3) && t.type == TargetType::kCirclesAsymmetric) {
          // Points out of order within their rows, or whole rows out of order, are what
          // findCirclesGrid returns for some asymmetric grids: the order rule re-sorts the rows
          // (the points themselves are the layout).
          ASSERT_TRUE(bad.ok) << bad.failure;
          for (std::size_t q = 0; q < truth.size(); ++q) {
            EXPECT_LT((bad.points[q] - truth[q]).norm(), 1e-9);
          }
          continue;
        }
        EXPECT_FALSE(bad.ok) << "k1 " << k1 << " " << targetTypeName(t.type) << " corruption " << k;
        EXPECT_NE(bad.failure.find("do not form"), std::string::npos) << bad.failure;
        best_corrupt = std::min(
            best_corrupt,
            internal::localLayoutFit(corrupt[k], objectPoints(t), t.rows, t.cols).worst_ratio);
      }
    }
  }
  std::printf(
      "[ report ] local layout fit (worst residual / spacing): distorted truth up to %.3f, "
      "corrupted layouts from %.3f; threshold %.3f\n",
      worst_true, best_corrupt, internal::kMaxLocalLayoutRatio);
  EXPECT_LT(worst_true, 0.5 * internal::kMaxLocalLayoutRatio);
  EXPECT_GT(best_corrupt, 2.0 * internal::kMaxLocalLayoutRatio);
}

TEST(DetectorLayout, RealSetGeometry) {
  // The geometry of the real set: 17 x 24 squares (16 x 23 inner corners) on 1920 x 1200
  // with k1 about -0.13, the board filling the frame. One homography leaves pixels of residual
  // there; the local fit does not.
  const CameraIntrinsics camera =
      makeCamera(1920, 1200, 1300.0, 1300.0, 955.0, 604.0, {-0.13, 0.0, 0.0, 0.0, 0.0});
  const TargetSpec t = makeGrid(TargetType::kChessboard, 16, 23, 25.0);
  for (const View& v : {View{{0, 0, 480}, 2, 10, 30}, View{{40, -30, 520}, -6, 25, 110}}) {
    const Transform pose = poseAt(t, v.centre, v.roll_deg, v.tilt_deg, v.axis_deg);
    const std::vector<Vector2d> truth = projected(camera, t, pose);
    const auto fit = internal::localLayoutFit(truth, objectPoints(t), t.rows, t.cols);
    const internal::GridLabelling ok = internal::canonicalGridOrder(truth, t, 20.0);
    std::printf(
        "[ report ] 16 x 23 corners, 1920 x 1200, k1 -0.13: one homography %.2f of the "
        "smallest spacing, local fit %.3f (%.2f px)\n",
        globalResidualRatio(truth, t), fit.worst_ratio, fit.worst_px);
    EXPECT_TRUE(ok.ok) << ok.failure;
    EXPECT_LT(fit.worst_ratio, 0.05);
  }
}

}  // namespace
}  // namespace pickcell::vision
