// The hard cases' common part: a lens, a board pose, the true image points, OpenCV's own
// detector as the reference, and one condition (lens, render options, views, an optional effect
// applied after rendering) run over both detectors with a printed tally. Used by
// test_detector_hard.cpp (distortion, scale, contrast) and test_detector_occlusion.cpp (glare,
// occluders).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/detector_internal.hpp"
#include "vision/target.hpp"

namespace pickcell::vision::hard_cases {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::rotX;
using geometry::rotZ;
using geometry::Transform;
using testing::makeCamera;
using testing::makeGrid;

constexpr int kWidth = 1022;
constexpr int kHeight = 768;

inline CameraIntrinsics lens(double fx, double k1) {
  return makeCamera(kWidth, kHeight, fx, fx * 1.001, 517.0, 380.0, {k1, 0.0, 0.0, 0.0, 0.0});
}

inline Vector3d boardCentre(const TargetSpec& t) {
  Vector3d c = Vector3d::Zero();
  for (const auto& p : objectPoints(t)) c += p;
  return c / static_cast<double>(t.pointCount());
}

// The board centre at `centre` (camera frame, mm), x axis at about `roll_deg` from image right,
// tilted by `tilt_deg` about an in-plane axis at `axis_deg`.
inline Transform poseAt(const TargetSpec& t, const Vector3d& centre, double roll_deg,
                        double tilt_deg, double axis_deg) {
  const geometry::Matrix3 tilt =
      rotZ(degToRad(axis_deg)) * rotX(degToRad(tilt_deg)) * rotZ(-degToRad(axis_deg));
  return makeTransform(rotZ(degToRad(roll_deg)) * tilt, centre) *
         makeTransform(geometry::Matrix3::Identity(), -boardCentre(t));
}

// The true image of each feature point: a chessboard corner's projection, a circle's disk
// centroid (a polygon of projected boundary points), which is what a centre detector measures.
inline std::vector<Vector2d> truthOf(const CameraIntrinsics& camera, const TargetSpec& t,
                                     const Transform& pose) {
  std::vector<Vector2d> out;
  for (const auto& p : objectPoints(t)) {
    if (t.type == TargetType::kChessboard) {
      out.push_back(project(camera, pose * p));
      continue;
    }
    constexpr int kN = 360;
    const double r = t.diameter_mm / 2;
    std::vector<Vector2d> poly;
    for (int k = 0; k < kN; ++k) {
      const double a = 2.0 * geometry::kPi * k / kN;
      poly.push_back(project(camera, pose * (p + Vector3d(r * std::cos(a), r * std::sin(a), 0.0))));
    }
    double area = 0;
    Vector2d c = Vector2d::Zero();
    for (int k = 0; k < kN; ++k) {
      const Vector2d& a = poly[static_cast<std::size_t>(k)];
      const Vector2d& b = poly[static_cast<std::size_t>((k + 1) % kN)];
      const double cross = a.x() * b.y() - b.x() * a.y();
      area += cross;
      c += (a + b) * cross;
    }
    out.push_back(c / (3.0 * area));
  }
  return out;
}

// OpenCV's own detectors with their defaults: for a chessboard either of its two (the sector
// based one and the older quad detector, which finds some boards the other does not, e.g. under
// a cable). Its blob detector looks for dark blobs only, so a light-on-dark grid is given to it
// inverted too: its best chance.
inline bool openCvFinds(const cv::Mat& image, const TargetSpec& t) {
  const cv::Size pattern(t.cols, t.rows);
  std::vector<cv::Point2f> points;
  if (t.type == TargetType::kChessboard) {
    return cv::findChessboardCornersSB(image, pattern, points,
                                       cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE) ||
           cv::findChessboardCorners(image, pattern, points);
  }
  const int flags = t.type == TargetType::kCirclesAsymmetric ? cv::CALIB_CB_ASYMMETRIC_GRID
                                                             : cv::CALIB_CB_SYMMETRIC_GRID;
  if (cv::findCirclesGrid(image, pattern, points, flags)) return true;
  const cv::Mat inverted = 255 - image;
  return cv::findCirclesGrid(inverted, pattern, points, flags);
}

struct View {
  Vector3d centre;
  double roll_deg, tilt_deg, axis_deg;
};

// What the cell puts in front of the sensor after rendering (glare, an occluder), given the
// camera, the board and its pose; none by default.
using Effect = std::function<void(cv::Mat& image, const CameraIntrinsics& camera,
                                  const TargetSpec& target, const Transform& camera_T_target)>;

struct Condition {
  std::string name;
  CameraIntrinsics camera;
  sim::RenderOptions options;
  std::vector<View> views;
  Effect effect = nullptr;
};

struct Tally {
  int views = 0;
  int opencv = 0;
  int pickcell = 0;  // found with every point within 0.5 px of the truth
  int thorough = 0;  // found by the thorough search alone (coarse_to_fine false)
  int partial = 0;   // of `pickcell`: chessboards found with some corners left out
};

// The coarse-to-fine search and its pre-checks must not lose a board the thorough search finds.
inline void expectAsFoundAsThorough(const cv::Mat& image, const TargetSpec& t, const Detection& d,
                                    const std::string& what, Tally* tally) {
  DetectorOptions thorough;
  thorough.coarse_to_fine = false;
  const Detection s = detectTarget(image, t, thorough);
  tally->thorough += s.found ? 1 : 0;
  if (!s.found) return;
  EXPECT_TRUE(d.found) << what << ": found by the thorough search only: " << d.failure;
  if (t.type == TargetType::kChessboard) {
    EXPECT_GE(internal::saddlePointCount(image), internal::minSaddlePoints(t)) << what;
  }
}

// Renders every view of `t` under `c`, runs both detectors and checks pickcell where OpenCV
// finds the board. Returns the tally.
inline Tally runCondition(const Condition& c, const TargetSpec& t, std::uint64_t seed) {
  const sim::PixelRayGrid rays(c.camera);
  std::mt19937_64 rng(seed);
  Tally tally;
  for (const View& v : c.views) {
    const Transform pose = poseAt(t, v.centre, v.roll_deg, v.tilt_deg, v.axis_deg);
    cv::Mat image = sim::renderTarget(rays, t, pose, c.options, rng);
    if (c.effect) c.effect(image, c.camera, t, pose);
    const std::vector<Vector2d> truth = truthOf(c.camera, t, pose);
    const bool opencv = openCvFinds(image, t);
    const Detection d = detectTarget(image, t);
    double worst = d.found ? 0.0 : std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < d.image_points.size(); ++k) {
      const auto& p = truth[static_cast<std::size_t>(d.object_indices[k])];
      worst = std::max(worst, (d.image_points[k] - p).norm());
    }
    // A chessboard may leave out corners that are no clean junction (at most a quarter).
    const bool good = d.found && 4 * d.image_points.size() >= 3 * truth.size() && worst < 0.5;
    tally.partial += good && d.image_points.size() < truth.size() ? 1 : 0;
    expectAsFoundAsThorough(image, t, d,
                            c.name + ", " + std::string(targetTypeName(t.type)) + ", view roll " +
                                std::to_string(v.roll_deg),
                            &tally);
    ++tally.views;
    tally.opencv += opencv ? 1 : 0;
    tally.pickcell += good ? 1 : 0;
    // Found means right, whatever OpenCV makes of the image: never a wrong point order.
    if (d.found) {
      EXPECT_TRUE(good) << c.name << ", " << targetTypeName(t.type) << ", view roll " << v.roll_deg
                        << ": found with a point " << worst << " px from the truth";
    }
    if (opencv) {
      EXPECT_TRUE(d.found) << c.name << ", " << targetTypeName(t.type) << ", view roll "
                           << v.roll_deg << " tilt " << v.tilt_deg << ": " << d.failure;
      if (d.found) {
        EXPECT_LT(worst, 0.5) << c.name << ", " << targetTypeName(t.type) << ", view roll "
                              << v.roll_deg << " tilt " << v.tilt_deg;
      }
    }
  }
  const std::string board = std::string(targetTypeName(t.type)) + " " + std::to_string(t.cols) +
                            " x " + std::to_string(t.rows);
  std::printf(
      "[ report ] %-38s %-26s pickcell %d/%d  OpenCV %d/%d  (thorough search alone %d; %d "
      "partial)\n",
      c.name.c_str(), board.c_str(), tally.pickcell, tally.views, tally.opencv, tally.views,
      tally.thorough, tally.partial);
  return tally;
}

inline TargetSpec chessboard() {
  return makeGrid(TargetType::kChessboard, 7, 10, 25.0);
}
// Many small squares, as the real 17 x 24-square board: the global homography's residual is
// large against their spacing.
inline TargetSpec fineChessboard() {
  return makeGrid(TargetType::kChessboard, 12, 17, 16.0);
}
inline TargetSpec asymmetric() {
  return testing::asymmetricGrid();
}  // 11 x 4, 20 mm, 12 mm circles
inline TargetSpec symmetric() {
  return makeGrid(TargetType::kCirclesSymmetric, 6, 9, 22.0, 11.0);
}
inline TargetSpec fineCircles() {
  return makeGrid(TargetType::kCirclesSymmetric, 9, 13, 18.0, 9.0);
}

// Circles three quarters of the pitch across: too close for a clean refinement window on the
// coarse pyramid level, so the grid is found there and handed on to full resolution.
inline TargetSpec packed() {
  return makeGrid(TargetType::kCirclesSymmetric, 6, 8, 14.0, 10.5);
}

inline sim::RenderOptions plain() {
  sim::RenderOptions o;
  o.blur_sigma_px = 0.7;
  o.noise_sigma = 2.0;
  return o;
}

// The asymmetric grid is 200 mm along its y axis: turned a quarter (roll 90) it lies along the
// image's long side. It has no symmetry, so any roll is unambiguous; the others keep theirs near
// image right.
inline double rollFor(const TargetSpec& t, double roll) {
  return t.type == TargetType::kCirclesAsymmetric ? roll + 90.0 : roll;
}

// The condition as `t` is imaged: its roll, and for a chessboard the same view at 640 x 480
// (cv::findChessboardCornersSB with CALIB_CB_ACCURACY takes seconds on larger images).
inline Condition forTarget(Condition c, const TargetSpec& t) {
  for (View& v : c.views) v.roll_deg = rollFor(t, v.roll_deg);
  if (t.type == TargetType::kChessboard) {
    const double s = 640.0 / kWidth;
    const CameraIntrinsics& k = c.camera;
    c.camera = makeCamera(640, 480, s * k.fx, s * k.fy, s * (k.cx + 0.5) - 0.5,
                          s * (k.cy + 0.5) - 0.5, k.distortion);
  }
  return c;
}

}  // namespace pickcell::vision::hard_cases
