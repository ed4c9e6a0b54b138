// The accuracy-check math against hand-computed cases.
#include <cmath>

#include <gtest/gtest.h>

#include "calibration/verify.hpp"
#include "geometry/pose_convention.hpp"

namespace pickcell::calibration {
namespace {

using geometry::degToRad;
using geometry::fromXyzMmRpyDeg;
using geometry::makeTransform;
using geometry::Matrix3;
using geometry::rotX;
using geometry::rotZ;
using geometry::Transform;
using geometry::Vector3;

Transform translation(double x, double y, double z) {
  return makeTransform(Matrix3::Identity(), Vector3(x, y, z));
}

// A camera 1 m out and 0.5 m up looking straight down (its x along base x, z along -z).
const Transform kBaseTCamera = makeTransform(rotX(geometry::kPi), Vector3(1000, 0, 500));
const Transform kFlangeTTarget = makeTransform(rotZ(degToRad(30)), Vector3(5, -10, 50));
const Transform kBaseTFlange = fromXyzMmRpyDeg({950, 40, 200, 180, 0, 45});

TEST(Verify, ExactMeasurementGivesZeroError) {
  const Transform camera_T_target = kBaseTCamera.inverse() * kBaseTFlange * kFlangeTTarget;
  const Transform predicted =
      predictBaseTFlange(Mount::kEyeToHand, kBaseTCamera, kFlangeTTarget, camera_T_target);
  const PoseError e = poseError(kBaseTFlange, predicted);
  for (double v : {e.x_mm, e.y_mm, e.z_mm, e.roll_deg, e.pitch_deg, e.yaw_deg, e.position_mm,
                   e.rotation_deg}) {
    EXPECT_NEAR(v, 0, 1e-9);
  }
}

TEST(Verify, CameraShiftAlongItsXMovesThePredictionAlongBaseX) {
  // The camera's x axis is the base's x axis, so a measurement 2 mm off along camera x predicts a
  // flange 2 mm off along base x, orientation unchanged.
  const Transform camera_T_target =
      translation(2, 0, 0) * kBaseTCamera.inverse() * kBaseTFlange * kFlangeTTarget;
  const PoseError e = poseError(kBaseTFlange, predictBaseTFlange(Mount::kEyeToHand, kBaseTCamera,
                                                                 kFlangeTTarget, camera_T_target));
  EXPECT_NEAR(e.x_mm, 2, 1e-9);
  EXPECT_NEAR(e.y_mm, 0, 1e-9);
  EXPECT_NEAR(e.z_mm, 0, 1e-9);
  EXPECT_NEAR(e.position_mm, 2, 1e-9);
  EXPECT_NEAR(e.rotation_deg, 0, 1e-7);
  // Depth (camera z = base -z): 3 mm farther from the camera is 3 mm lower.
  const Transform deeper =
      translation(0, 0, 3) * kBaseTCamera.inverse() * kBaseTFlange * kFlangeTTarget;
  const PoseError d = poseError(
      kBaseTFlange, predictBaseTFlange(Mount::kEyeToHand, kBaseTCamera, kFlangeTTarget, deeper));
  EXPECT_NEAR(d.z_mm, -3, 1e-9);
  EXPECT_NEAR(d.x_mm, 0, 1e-9);
}

TEST(Verify, RotationAboutTheFlangeAxisIsAYawError) {
  // Flange upright (identity rotation), target at the flange origin: turning the measured target
  // by 3 deg about its z turns the predicted flange by 3 deg about base z, in place.
  const Transform base_T_flange = translation(500, 0, 300);
  const Transform flange_T_target = Transform::Identity();
  const Transform camera_T_target =
      kBaseTCamera.inverse() * base_T_flange * makeTransform(rotZ(degToRad(3)), Vector3::Zero());
  const PoseError e = poseError(
      base_T_flange,
      predictBaseTFlange(Mount::kEyeToHand, kBaseTCamera, flange_T_target, camera_T_target));
  EXPECT_NEAR(e.yaw_deg, 3, 1e-9);
  EXPECT_NEAR(e.roll_deg, 0, 1e-9);
  EXPECT_NEAR(e.pitch_deg, 0, 1e-9);
  EXPECT_NEAR(e.rotation_deg, 3, 1e-9);
  EXPECT_NEAR(e.position_mm, 0, 1e-9);
}

TEST(Verify, AngleDifferencesWrapAround180) {
  const Transform recorded = fromXyzMmRpyDeg({0, 0, 500, 0, 0, 179});
  const Transform predicted = fromXyzMmRpyDeg({0, 0, 500, 0, 0, -179});
  const PoseError e = poseError(recorded, predicted);
  EXPECT_NEAR(e.yaw_deg, 2, 1e-9);
  EXPECT_NEAR(e.rotation_deg, 2, 1e-9);
  const PoseError back = poseError(predicted, recorded);
  EXPECT_NEAR(back.yaw_deg, -2, 1e-9);
}

TEST(Verify, EyeInHandChain) {
  // Camera 100 mm out along the flange z, same axes; flange pointing down (roll 180).
  const Transform flange_T_camera = translation(0, 0, 100);
  const Transform base_T_target = makeTransform(rotZ(degToRad(10)), Vector3(600, 100, 0));
  const Transform base_T_flange = fromXyzMmRpyDeg({600, 100, 400, 180, 0, 0});
  const Transform camera_T_target =
      flange_T_camera.inverse() * base_T_flange.inverse() * base_T_target;
  const PoseError exact = poseError(
      base_T_flange,
      predictBaseTFlange(Mount::kEyeInHand, flange_T_camera, base_T_target, camera_T_target));
  EXPECT_NEAR(exact.position_mm, 0, 1e-9);
  EXPECT_NEAR(exact.rotation_deg, 0, 1e-7);
  // The target measured 1 mm farther away: the camera (and the flange) must be 1 mm higher,
  // since the camera looks down base -z.
  const PoseError e =
      poseError(base_T_flange, predictBaseTFlange(Mount::kEyeInHand, flange_T_camera, base_T_target,
                                                  translation(0, 0, 1) * camera_T_target));
  EXPECT_NEAR(e.z_mm, 1, 1e-9);
  EXPECT_NEAR(e.x_mm, 0, 1e-9);
  EXPECT_NEAR(e.y_mm, 0, 1e-9);
  EXPECT_NEAR(e.rotation_deg, 0, 1e-7);
}

TEST(Verify, SummaryIsMaxAbsAndRms) {
  PoseError a;
  a.x_mm = 3;
  a.yaw_deg = -1;
  a.position_mm = 3;
  PoseError b;
  b.x_mm = -4;
  b.yaw_deg = 0.5;
  b.position_mm = 4;
  const ErrorStats s = summarise({a, b});
  EXPECT_EQ(s.count, 2);
  EXPECT_DOUBLE_EQ(s.max_abs.x_mm, 4);
  EXPECT_DOUBLE_EQ(s.max_abs.yaw_deg, 1);
  EXPECT_DOUBLE_EQ(s.rms.x_mm, std::sqrt(12.5));
  EXPECT_DOUBLE_EQ(s.rms.yaw_deg, std::sqrt(1.25 / 2));
  EXPECT_DOUBLE_EQ(s.rms.position_mm, std::sqrt(12.5));
  EXPECT_DOUBLE_EQ(s.rms.y_mm, 0);
  EXPECT_EQ(summarise({}).count, 0);

  VerifyReport report;
  VerifiedSample ok;
  ok.ok = true;
  ok.error = a;
  VerifiedSample skipped;
  skipped.error = b;  // not ok: must not count
  report.samples = {ok, skipped};
  finishReport(report);
  EXPECT_EQ(report.stats.count, 1);
  EXPECT_DOUBLE_EQ(report.stats.max_abs.x_mm, 3);
}

}  // namespace
}  // namespace pickcell::calibration
