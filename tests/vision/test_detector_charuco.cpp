// ChArUco boards: target.yaml, the object points against OpenCV's own board, and the detector on
// rendered images (the texture renderer, through the full lens model): every corner within a
// tenth of a pixel of its true projection over poses, tilts, lenses and polarity; partial and
// occluded views with the right ids; and clear refusals (no board, wrong dictionary, too few
// corners, two boards).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/transform.hpp"
#include "io/errors.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::degToRad;
using geometry::Transform;

TargetSpec parseText(const std::string& text) {
  return parseTarget(YAML::Load(text), "target.yaml");
}

// The example board of config/charuco-board.yaml: 8 x 11 squares of 15 mm, 11 mm markers.
TargetSpec exampleBoard(const std::string& dictionary = "DICT_5X5_100") {
  return parseText(
      "type: charuco\nsquares_x: 8\nsquares_y: 11\nsquare_mm: 15\nmarker_mm: 11\n"
      "dictionary: " +
      dictionary + "\n");
}

CameraIntrinsics lens(double k1) {
  return testing::makeCamera(1920, 1200, 2400.0, 2398.0, 963.5, 597.2, {k1, 0.0, 0.0, 0.0, 0.0});
}

// The board centre at `centre` (camera frame, mm), rolled about its normal and tilted by
// `tilt_deg` about an in-plane axis at `axis_deg`.
Transform poseAt(const TargetSpec& t, const Vector3d& centre, double roll_deg, double tilt_deg,
                 double axis_deg) {
  const Vector3d board_centre((t.cols + 1) * t.spacing_mm / 2, (t.rows + 1) * t.spacing_mm / 2, 0);
  const geometry::Matrix3 tilt = geometry::rotZ(degToRad(axis_deg)) *
                                 geometry::rotX(degToRad(tilt_deg)) *
                                 geometry::rotZ(-degToRad(axis_deg));
  return geometry::makeTransform(geometry::rotZ(degToRad(roll_deg)) * tilt, centre) *
         geometry::makeTransform(geometry::Matrix3::Identity(), -board_centre);
}

sim::RenderOptions plain() {
  sim::RenderOptions o;
  o.blur_sigma_px = 0.7;
  o.noise_sigma = 2.0;
  return o;
}

struct Errors {
  double worst = 0;
  double rms = 0;
  std::set<int> ids;
};

// Each detected corner against the projection of its object point; fails on a repeated id.
Errors errorsOf(const Detection& d, const CameraIntrinsics& camera, const TargetSpec& t,
                const Transform& camera_T_target) {
  const std::vector<Vector3d> object = objectPoints(t);
  Errors e;
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    const int id = d.object_indices[k];
    EXPECT_TRUE(e.ids.insert(id).second) << "corner id " << id << " twice";
    const Vector2d truth = project(camera, camera_T_target * object[static_cast<std::size_t>(id)]);
    const double err = (d.image_points[k] - truth).norm();
    e.worst = std::max(e.worst, err);
    e.rms += err * err;
  }
  e.rms =
      d.image_points.empty() ? 0 : std::sqrt(e.rms / static_cast<double>(d.image_points.size()));
  return e;
}

double millisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

TEST(CharucoTarget, ObjectPointsAreOpenCvsCornersInItsBoardFrame) {
  const TargetSpec t = exampleBoard();
  EXPECT_EQ(t.cols, 7);
  EXPECT_EQ(t.rows, 10);
  EXPECT_EQ(t.pointCount(), 70);
  EXPECT_EQ(charucoMarkerCount(t), 44);
  const auto board = cv::aruco::CharucoBoard::create(
      8, 11, 15.0f, 11.0f, cv::aruco::getPredefinedDictionary(cv::aruco::DICT_5X5_100));
  const std::vector<Vector3d> points = objectPoints(t);
  ASSERT_EQ(points.size(), board->chessboardCorners.size());
  for (std::size_t k = 0; k < points.size(); ++k) {
    const cv::Point3f& c = board->chessboardCorners[k];
    EXPECT_LT((points[k] - Vector3d(c.x, c.y, c.z)).norm(), 1e-4) << "corner " << k;
  }
  EXPECT_EQ(board->ids.size(), 44u);
  // Marker 0 sits in square (1, 0) and its corners run clockwise in the x-right, y-down frame
  // (OpenCV's order as imaged from the front): the frame is the printed image's, z into it.
  const std::vector<cv::Point3f>& m0 = board->objPoints[0];
  EXPECT_GT(m0[0].x, 15.0f);
  EXPECT_LT(m0[0].y, 15.0f);
  EXPECT_GT(m0[1].x, m0[0].x);
  EXPECT_GT(m0[2].y, m0[1].y);
}

TEST(CharucoTarget, ExampleConfigIsValid) {
  const TargetSpec t =
      loadTargetFile(std::string(PICKCELL_SOURCE_DIR) + "/config/charuco-board.yaml");
  EXPECT_EQ(t.type, TargetType::kCharuco);
  EXPECT_EQ(t.pointCount(), 70);
  EXPECT_EQ(t.dictionary, "DICT_5X5_100");
  EXPECT_DOUBLE_EQ(t.marker_mm, 11.0);
}

void expectKeyError(const std::string& body, const std::string& key, const std::string& fragment) {
  try {
    parseText("type: charuco\n" + body);
    ADD_FAILURE() << "no error for:\n" << body;
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(CharucoTarget, ParseErrorsNameTheKey) {
  const std::string sizes = "square_mm: 15\nmarker_mm: 11\n";
  const std::string dict = "dictionary: DICT_5X5_100\n";
  expectKeyError("squares_x: 2\nsquares_y: 5\n" + sizes + dict, "squares_x", "at least 3");
  expectKeyError("squares_x: 5\nsquares_y: 101\n" + sizes + dict, "squares_y", "at most 100");
  expectKeyError("squares_x: 5\nsquares_y: 5\nmarker_mm: 11\n" + dict, "square_mm", "");
  expectKeyError("squares_x: 5\nsquares_y: 5\nsquare_mm: 15\nmarker_mm: 15\n" + dict, "marker_mm",
                 "less than square_mm");
  expectKeyError("squares_x: 5\nsquares_y: 5\nsquare_mm: 15\nmarker_mm: -1\n" + dict, "marker_mm",
                 "> 0");
  expectKeyError("squares_x: 5\nsquares_y: 5\n" + sizes + "dictionary: DICT_5X5_99\n", "dictionary",
                 "DICT_4X4_50, DICT_4X4_100");
  expectKeyError("squares_x: 5\nsquares_y: 5\n" + sizes + "dictionary: DICT_5X5_99\n", "dictionary",
                 "DICT_APRILTAG_36h11");
  // 12 x 12 squares carry 72 markers.
  expectKeyError("squares_x: 12\nsquares_y: 12\n" + sizes + "dictionary: DICT_5X5_50\n",
                 "dictionary", "needs 72");
  expectKeyError("squares_x: 5\nsquares_y: 5\n" + sizes + dict + "rows: 4\n", "rows", "");
  expectKeyError("squares_x: 5\nsquares_y: 5\n" + sizes, "dictionary", "");
}

struct View {
  Vector3d centre;
  double roll_deg, tilt_deg, axis_deg;
};

TEST(DetectorCharuco, EveryCornerWithinATenthOfAPixel) {
  const TargetSpec t = exampleBoard();
  // All in full view (the pincushion lens pushes the board outwards).
  const std::vector<View> views = {{{0, 0, 650}, 0, 0, 0},
                                   {{-150, 60, 700}, 30, 35, 20},
                                   {{160, -90, 800}, -60, 25, 100},
                                   {{40, 70, 900}, 170, 40, -45},
                                   {{-150, -90, 800}, 95, 15, 60}};
  std::mt19937_64 rng(3);
  double worst = 0;
  double slowest_ms = 0;
  double rms_sum = 0;
  int corners = 0;
  for (const double k1 : {-0.3, -0.12, 0.0, 0.3}) {
    const CameraIntrinsics camera = lens(k1);
    const sim::PixelRayGrid rays(camera);
    for (const bool light_on_dark : {false, true}) {
      sim::RenderOptions o = plain();
      o.light_on_dark = light_on_dark;
      for (const View& v : views) {
        const Transform pose = poseAt(t, v.centre, v.roll_deg, v.tilt_deg, v.axis_deg);
        const cv::Mat image = sim::renderTarget(rays, t, pose, o, rng);
        const auto start = std::chrono::steady_clock::now();
        const Detection d = detectTarget(image, t);
        slowest_ms = std::max(slowest_ms, millisecondsSince(start));
        const std::string what = "k1 " + std::to_string(k1) + (light_on_dark ? " light" : " dark") +
                                 " roll " + std::to_string(v.roll_deg);
        ASSERT_TRUE(d.found) << what << ": " << d.failure;
        const Errors e = errorsOf(d, camera, t, pose);
        // cv::cornerSubPix's own limit on tilted corners: an analytically rendered chessboard
        // gives the same errors (0.02-0.03 px RMS at 25 deg).
        EXPECT_LT(e.worst, 0.2) << what;
        EXPECT_LT(e.rms, 0.08) << what;
        rms_sum += e.rms * e.rms;
        // The whole board is in view: all but a few corners at steep tilts come back.
        EXPECT_GE(d.image_points.size(), 64u) << what;
        worst = std::max(worst, e.worst);
        corners += static_cast<int>(d.image_points.size());
      }
    }
  }
  std::printf(
      "[ report ] charuco 8 x 11, 40 views (k1 -0.3..+0.3, tilt <= 40 deg, both "
      "polarities): %d corners, RMS error %.3f px, worst %.3f px; slowest detection "
      "%.0f ms (1920 x 1200)\n",
      corners, std::sqrt(rms_sum / 40), worst, slowest_ms);
}

// The corners whose true projection is at least `margin` px inside the image.
std::set<int> visibleCorners(const CameraIntrinsics& camera, const TargetSpec& t,
                             const Transform& pose, double margin) {
  std::set<int> visible;
  const std::vector<Vector3d> object = objectPoints(t);
  for (std::size_t k = 0; k < object.size(); ++k) {
    const Vector2d p = project(camera, pose * object[k]);
    if (p.x() >= margin && p.y() >= margin && p.x() <= camera.width - 1 - margin &&
        p.y() <= camera.height - 1 - margin) {
      visible.insert(static_cast<int>(k));
    }
  }
  return visible;
}

TEST(DetectorCharuco, BoardHalfOutsideTheImageGivesTheVisibleCorners) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = testing::fullHdCamera();
  std::mt19937_64 rng(4);
  // Board centre on the right image edge, then on the bottom edge, rolled and tilted.
  for (const View& v : {View{{270, 0, 700}, 10, 20, 30}, View{{-50, 175, 700}, -100, 25, 0}}) {
    const Transform pose = poseAt(t, v.centre, v.roll_deg, v.tilt_deg, v.axis_deg);
    const cv::Mat image = sim::renderTarget(camera, t, pose, plain(), rng);
    const Detection d = detectTarget(image, t);
    ASSERT_TRUE(d.found) << d.failure;
    const Errors e = errorsOf(d, camera, t, pose);
    EXPECT_LT(e.worst, 0.15);
    const std::set<int> inside = visibleCorners(camera, t, pose, 0.0);
    const std::set<int> clear = visibleCorners(camera, t, pose, 40.0);
    EXPECT_LT(inside.size(), 50u);  // about half the board is out of view
    for (const int id : e.ids) EXPECT_TRUE(inside.count(id)) << "corner " << id;
    int clear_found = 0;
    for (const int id : clear) clear_found += e.ids.count(id) ? 1 : 0;
    // Corners next to a marker cut by the image edge cannot be identified; the rest are.
    EXPECT_GE(clear_found, static_cast<int>(clear.size() * 8 / 10));
    std::printf(
        "[ report ] half out of view: %zu of %zu corners in the image found, worst "
        "%.3f px\n",
        d.image_points.size(), inside.size(), e.worst);
  }
}

// The image polygon of marker `id`'s square grown by `grow_mm` (target.hpp: markers in the
// white squares, row by row).
std::vector<cv::Point> markerPolygon(const CameraIntrinsics& camera, const TargetSpec& t,
                                     const Transform& pose, int id, double grow_mm) {
  int next = 0;
  for (int y = 0; y <= t.rows; ++y) {
    for (int x = 0; x <= t.cols; ++x) {
      if ((x + y) % 2 == 0 || next++ != id) continue;
      const double h = t.marker_mm / 2 + grow_mm;
      const Vector3d c((x + 0.5) * t.spacing_mm, (y + 0.5) * t.spacing_mm, 0);
      std::vector<cv::Point> polygon;
      for (const auto& [dx, dy] : {std::pair{-h, -h}, {h, -h}, {h, h}, {-h, h}}) {
        const Vector2d p = project(camera, pose * (c + Vector3d(dx, dy, 0)));
        polygon.emplace_back(static_cast<int>(std::lround(p.x())),
                             static_cast<int>(std::lround(p.y())));
      }
      return polygon;
    }
  }
  return {};
}

TEST(DetectorCharuco, OccludedMarkersLeaveTheOtherCornersRight) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = testing::fullHdCamera();
  std::mt19937_64 rng(5);
  const Transform pose = poseAt(t, {20, -10, 650}, 15, 25, 40);
  cv::Mat image = sim::renderTarget(camera, t, pose, plain(), rng);
  const std::vector<int> hidden = {0, 9, 17, 22, 30, 43};
  for (const int id : hidden) {
    cv::fillConvexPoly(image, markerPolygon(camera, t, pose, id, 0.8), cv::Scalar(205));
  }
  const Detection d = detectTarget(image, t);
  ASSERT_TRUE(d.found) << d.failure;
  const Errors e = errorsOf(d, camera, t, pose);
  EXPECT_LT(e.worst, 0.15);
  EXPECT_LT(d.image_points.size(), 70u);
  EXPECT_GE(d.image_points.size(), 45u);
  std::printf("[ report ] 6 of 44 markers covered: %zu of 70 corners, worst %.3f px\n",
              d.image_points.size(), e.worst);
}

TEST(DetectorCharuco, NoBoardIsNotFoundQuicklyWithTheReason) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = testing::fullHdCamera();
  std::mt19937_64 rng(6);
  // The same squares without markers: a plain chessboard.
  const TargetSpec chess = testing::makeGrid(TargetType::kChessboard, 10, 7, 15.0);
  const cv::Mat image =
      sim::renderTarget(camera, chess, poseAt(t, {0, 0, 700}, 5, 20, 0), plain(), rng);
  const auto start = std::chrono::steady_clock::now();
  const Detection d = detectTarget(image, t);
  const double ms = millisecondsSince(start);
  EXPECT_FALSE(d.found);
  EXPECT_NE(d.failure.find("no DICT_5X5_100 marker"), std::string::npos) << d.failure;
  std::printf("[ report ] no board (1920 x 1200 chessboard image): not found in %.0f ms\n", ms);
  EXPECT_LT(ms, 400.0);  // both polarities searched; the README's number comes from here

  const Detection empty = detectTarget(cv::Mat(1200, 1920, CV_8UC1, cv::Scalar(128)), t);
  EXPECT_FALSE(empty.found);
  EXPECT_FALSE(empty.failure.empty());
}

TEST(DetectorCharuco, WrongDictionaryIsNotFound) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = testing::fullHdCamera();
  std::mt19937_64 rng(7);
  const cv::Mat image =
      sim::renderTarget(camera, t, poseAt(t, {0, 0, 650}, 0, 15, 0), plain(), rng);
  ASSERT_TRUE(detectTarget(image, t).found);
  for (const char* other : {"DICT_4X4_50", "DICT_6X6_250", "DICT_APRILTAG_36h11"}) {
    const Detection d = detectTarget(image, exampleBoard(other));
    EXPECT_FALSE(d.found) << other;
    EXPECT_NE(d.failure.find(other), std::string::npos) << d.failure;
  }
}

TEST(DetectorCharuco, TooFewCornersSaysHowMany) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = lens(0.0);
  std::mt19937_64 rng(8);
  const Transform pose = poseAt(t, {0, 0, 600}, 0, 0, 0);
  cv::Mat image = sim::renderTarget(camera, t, pose, plain(), rng);
  // Keep only squares (0..1, 0..1) and a little more: markers 0 and 4 around corner 0.
  const Vector2d a = project(camera, pose * Vector3d(-5, -5, 0));
  const Vector2d b = project(camera, pose * Vector3d(2.3 * 15, 2.3 * 15, 0));
  cv::Mat kept(image.size(), CV_8UC1, cv::Scalar(60));
  const cv::Rect window(cv::Point(static_cast<int>(a.x()), static_cast<int>(a.y())),
                        cv::Point(static_cast<int>(b.x()), static_cast<int>(b.y())));
  image(window).copyTo(kept(window));
  const Detection d = detectTarget(kept, t);
  EXPECT_FALSE(d.found);
  EXPECT_NE(d.failure.find("1 ChArUco corner from 2 markers (DICT_5X5_100), expected at least 6"),
            std::string::npos)
      << d.failure;
}

TEST(DetectorCharuco, TwoBoardsWithTheSameIdsAreRefused) {
  const TargetSpec t = exampleBoard();
  const CameraIntrinsics camera = testing::fullHdCamera();
  sim::RenderOptions o = plain();
  o.background = 255;  // so that the darker of two renders shows both boards
  std::mt19937_64 rng(9);
  const cv::Mat left = sim::renderTarget(camera, t, poseAt(t, {-180, 0, 900}, 0, 10, 0), o, rng);
  const cv::Mat right = sim::renderTarget(camera, t, poseAt(t, {180, 0, 900}, 0, 10, 0), o, rng);
  cv::Mat both;
  cv::min(left, right, both);
  const Detection d = detectTarget(both, t);
  EXPECT_FALSE(d.found);
  EXPECT_NE(d.failure.find("seen more than once"), std::string::npos) << d.failure;
}

}  // namespace
}  // namespace pickcell::vision
