// Hard images, rendered, part two: what stands between the camera and the board in a real cell.
// A specular highlight (a lamp on a glossy board), an occluder over the board's margin (a gripper
// finger), a thin cable across the features, and a hand over a corner of the features. Wherever
// OpenCV's own detector finds the board, pickcell must find it with every point within 0.5 px of
// the truth; wherever pickcell reports a board, its points must be right; a board that has lost
// features is refused with a reason. The rates are printed for the README.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "hard_cases.hpp"
#include "sim/image_effects.hpp"
#include "sim/render.hpp"

namespace pickcell::vision {
namespace {

using namespace hard_cases;  // NOLINT(google-build-using-namespace): the suite's own helpers

// The board's features in the target frame (mm, z = 0): the bounding box of the feature points
// grown by what is drawn around them (a square beyond the inner chessboard corners, a radius).
struct Box {
  double x0, y0, x1, y1;
};
Box featureBox(const TargetSpec& t) {
  Box b{1e9, 1e9, -1e9, -1e9};
  for (const Vector3d& p : objectPoints(t)) {
    b = {std::min(b.x0, p.x()), std::min(b.y0, p.y()), std::max(b.x1, p.x()),
         std::max(b.y1, p.y())};
  }
  const double pad = t.type == TargetType::kChessboard ? t.spacing_mm : t.diameter_mm / 2.0;
  return {b.x0 - pad, b.y0 - pad, b.x1 + pad, b.y1 + pad};
}

Vector2d imageOf(const CameraIntrinsics& camera, const Transform& camera_T_target, double x,
                 double y) {
  return project(camera, camera_T_target * Vector3d(x, y, 0.0));
}

// The board points (target frame, mm) of a quadrilateral, imaged.
std::vector<Vector2d> imagedQuad(const CameraIntrinsics& camera, const Transform& pose,
                                 const std::vector<Eigen::Vector2d>& corners_mm) {
  std::vector<Vector2d> out;
  for (const auto& c : corners_mm) out.push_back(imageOf(camera, pose, c.x(), c.y()));
  return out;
}

// Pixels per millimetre on the board near its centre, along x.
double pixelsPerMm(const CameraIntrinsics& camera, const TargetSpec& t, const Transform& pose) {
  const Vector3d c = boardCentre(t);
  return (imageOf(camera, pose, c.x() + 1.0, c.y()) - imageOf(camera, pose, c.x(), c.y())).norm();
}

// A highlight `peak` grey levels high centred on the board point a third of the way across the
// features, `sigma_spacings` board spacings wide.
Effect glare(double peak, double sigma_spacings) {
  return [=](cv::Mat& image, const CameraIntrinsics& camera, const TargetSpec& t,
             const Transform& pose) {
    const Box b = featureBox(t);
    sim::GlareSpot spot;
    spot.centre_px = imageOf(camera, pose, b.x0 + (b.x1 - b.x0) / 3, b.y0 + (b.y1 - b.y0) / 3);
    spot.sigma_px = sigma_spacings * t.spacing_mm * pixelsPerMm(camera, t, pose);
    spot.peak = peak;
    sim::addGlare(image, spot);
  };
}

// A finger reaching in from outside the board across its margin, stopping a third of a spacing
// short of the features: the board's outline is broken, every feature is whole.
Effect fingerOverTheMargin() {
  return [](cv::Mat& image, const CameraIntrinsics& camera, const TargetSpec& t,
            const Transform& pose) {
    const Box f = featureBox(t);
    const double s = t.spacing_mm;
    const double y = (f.y0 + f.y1) / 2;
    const double tip = f.x0 - s / 3;
    sim::addOccluder(image, {imagedQuad(camera, pose,
                                        {{tip - 4 * s, y - 0.6 * s},
                                         {tip, y - 0.5 * s},
                                         {tip, y + 0.5 * s},
                                         {tip - 4 * s, y + 0.6 * s}}),
                             35});
  };
}

// A cable, a fifth of a spacing thick, diagonally across the whole board.
Effect cableAcrossTheBoard() {
  return [](cv::Mat& image, const CameraIntrinsics& camera, const TargetSpec& t,
            const Transform& pose) {
    const Box f = featureBox(t);
    const double s = t.spacing_mm;
    const double w = 0.1 * s;
    sim::addOccluder(image, {imagedQuad(camera, pose,
                                        {{f.x0 - 2 * s, f.y0 - 2 * s - w},
                                         {f.x1 + 2 * s, f.y1 + 2 * s - w},
                                         {f.x1 + 2 * s, f.y1 + 2 * s + w},
                                         {f.x0 - 2 * s, f.y0 - 2 * s + w}}),
                             20});
  };
}

// A hand over one corner of the features: the first two rows and columns are hidden.
Effect handOverACorner() {
  return [](cv::Mat& image, const CameraIntrinsics& camera, const TargetSpec& t,
            const Transform& pose) {
    const Box f = featureBox(t);
    const double s = t.spacing_mm;
    const double x = f.x0 + 1.6 * s, y = f.y0 + 1.6 * s;
    sim::addOccluder(
        image,
        {imagedQuad(camera, pose,
                    {{f.x0 - 3 * s, f.y0 - 3 * s}, {x, f.y0 - 3 * s}, {x, y}, {f.x0 - 3 * s, y}}),
         90});
  };
}

std::vector<View> views() {
  return {
      {{-20, 10, 600}, 5, 20, 30}, {{40, -30, 700}, -10, 35, 80}, {{-50, -20, 550}, 15, 15, -60}};
}

struct Case {
  const char* name;
  Effect effect;
  bool features_hidden;  // some features are gone: every detector must refuse
};

TEST(DetectorOcclusion, GlareFingersCablesAndHands) {
  const std::vector<Case> cases = {
      {"glare, +140 grey levels, 1.5 spacings", glare(140.0, 1.5), false},
      {"glare, saturating, 1 spacing", glare(400.0, 1.0), false},
      {"finger over the board margin", fingerOverTheMargin(), false},
      {"cable across the board", cableAcrossTheBoard(), false},
      {"hand over a corner of the features", handOverACorner(), true},
  };
  for (const Case& k : cases) {
    for (const TargetSpec& t : {chessboard(), asymmetric(), symmetric()}) {
      Condition c{k.name, lens(1000.0, -0.12), plain(), views(), k.effect};
      const Tally tally = runCondition(forTarget(c, t), t, 41);
      if (k.features_hidden) {
        EXPECT_EQ(tally.pickcell, 0) << k.name << " " << targetTypeName(t.type);
        EXPECT_EQ(tally.opencv, 0) << k.name << " " << targetTypeName(t.type);
      }
    }
  }
}

TEST(DetectorOcclusion, AHiddenCornerIsRefusedWithAReason) {
  const TargetSpec t = symmetric();
  const Condition c =
      forTarget({"hand", lens(1000.0, -0.12), plain(), views(), handOverACorner()}, t);
  const View& v = c.views.front();
  const Transform pose = poseAt(t, v.centre, v.roll_deg, v.tilt_deg, v.axis_deg);
  std::mt19937_64 rng(3);
  cv::Mat image = sim::renderTarget(c.camera, t, pose, c.options, rng);
  c.effect(image, c.camera, t, pose);
  const Detection d = detectTarget(image, t);
  ASSERT_FALSE(d.found);
  EXPECT_NE(d.failure.find("circle"), std::string::npos) << d.failure;
}

TEST(ImageEffects, GlareSaturatesAndOccludersPaint) {
  cv::Mat image(100, 100, CV_8UC1, cv::Scalar(200));
  sim::addGlare(image, {{50.0, 50.0}, 10.0, 100.0});
  EXPECT_EQ(image.at<std::uint8_t>(50, 50), 255);  // 300 clipped
  EXPECT_EQ(image.at<std::uint8_t>(50, 90), 200);  // 4 sigma away: 0.03 levels
  EXPECT_GT(image.at<std::uint8_t>(50, 65), 200);
  sim::addOccluder(image, {{{10.0, 10.0}, {30.0, 10.0}, {30.0, 30.0}, {10.0, 30.0}}, 7});
  EXPECT_EQ(image.at<std::uint8_t>(20, 20), 7);
  EXPECT_EQ(image.at<std::uint8_t>(95, 95), 200);
  cv::Mat colour(10, 10, CV_8UC3);
  EXPECT_THROW(sim::addGlare(colour, {}), std::invalid_argument);
  EXPECT_THROW(sim::addOccluder(image, {{{1.0, 1.0}, {2.0, 2.0}}, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace pickcell::vision
