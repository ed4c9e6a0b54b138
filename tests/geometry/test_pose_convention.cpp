#include <gtest/gtest.h>

#include <random>

#include "geometry/pose_convention.hpp"

namespace pickcell::geometry {
namespace {

Transform randomTransform(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> t(-1500.0, 1500.0);
  std::normal_distribution<double> q(0.0, 1.0);
  Eigen::Quaterniond rotation(q(rng), q(rng), q(rng), q(rng));
  rotation.normalize();
  return makeTransform(rotation.toRotationMatrix(), Vector3(t(rng), t(rng), t(rng)));
}

void expectNear(const Transform& a, const Transform& b, double tol = 1e-9) {
  EXPECT_LT((a.matrix() - b.matrix()).cwiseAbs().maxCoeff(), tol) << "a=\n"
                                                                  << a.matrix() << "\nb=\n"
                                                                  << b.matrix();
}

TEST(PoseConvention, EveryConventionRoundTripsRandomPoses) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 500; ++i) {
    const Transform a_T_b = randomTransform(rng);
    for (PoseConvention c : allPoseConventions()) {
      const std::vector<double> values = toValues(c, a_T_b);
      ASSERT_EQ(values.size(), columnNames(c).size()) << conventionName(c);
      expectNear(fromValues(c, values), a_T_b, 1e-8);
    }
  }
}

TEST(PoseConvention, NamesParseBack) {
  for (PoseConvention c : allPoseConventions()) {
    EXPECT_EQ(parsePoseConvention(conventionName(c)), c);
  }
  EXPECT_FALSE(parsePoseConvention("xyz_rpy").has_value());
}

TEST(PoseConvention, RpyIsZYXComposition) {
  // R = Rz(yaw) Ry(pitch) Rx(roll), checked on a point: roll 90 about x maps y to z, then yaw 90
  // about z maps x to y.
  const Transform t = fromXyzMmRpyDeg({10, 20, 30, 90, 0, 90});
  const Vector3 p = t.linear() * Vector3::UnitY();
  EXPECT_NEAR((p - Vector3::UnitZ()).norm(), 0.0, 1e-12);
  const Vector3 q = t.linear() * Vector3::UnitX();
  EXPECT_NEAR((q - Vector3::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.translation() - Vector3(10, 20, 30)).norm(), 0.0, 1e-12);
  const Matrix3 expected = rotZ(degToRad(33)) * rotY(degToRad(-21)) * rotX(degToRad(140));
  EXPECT_LT((fromXyzMmRpyDeg({0, 0, 0, 140, -21, 33}).linear() - expected).norm(), 1e-12);
}

TEST(PoseConvention, RpyValuesComeBackAsGiven) {
  const XyzRpy in{140.10, 913.34, 22.096, 179.92, 0.0002, 90.004};
  const XyzRpy out = toXyzMmRpyDeg(fromXyzMmRpyDeg(in));
  EXPECT_NEAR(out.x_mm, in.x_mm, 1e-9);
  EXPECT_NEAR(out.roll_deg, in.roll_deg, 1e-9);
  EXPECT_NEAR(out.pitch_deg, in.pitch_deg, 1e-9);
  EXPECT_NEAR(out.yaw_deg, in.yaw_deg, 1e-9);
}

TEST(PoseConvention, GimbalLockKeepsTheRotation) {
  const Transform t = fromXyzMmRpyDeg({0, 0, 0, 30, 90, 10});
  const XyzRpy p = toXyzMmRpyDeg(t);
  EXPECT_NEAR(p.pitch_deg, 90.0, 1e-6);
  expectNear(fromXyzMmRpyDeg(p), t, 1e-7);
}

TEST(PoseConvention, UniversalRobotsRotationVectorAndMetres) {
  // 90 deg about z, 0.5 m along x.
  const double values[] = {0.5, 0.0, 0.0, 0.0, 0.0, kPi / 2};
  const Transform t = fromValues(PoseConvention::kXyzMRotvecRad, values);
  EXPECT_NEAR(t.translation().x(), 500.0, 1e-9);
  EXPECT_NEAR((t.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
}

TEST(PoseConvention, AbbQuaternionIsWFirst) {
  // w = cos(45 deg), z = sin(45 deg): 90 deg about z.
  const double s = std::sqrt(0.5);
  const double values[] = {1, 2, 3, s, 0, 0, s};
  const Transform t = fromValues(PoseConvention::kXyzMmQuatWxyz, values);
  EXPECT_NEAR((t.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
  const double bad[] = {1, 2, 3, 0.5, 0, 0, 0.5};
  EXPECT_THROW(fromValues(PoseConvention::kXyzMmQuatWxyz, bad), std::invalid_argument);
}

TEST(PoseConvention, MetreConventionsRoundTripWithin1e9) {
  std::mt19937_64 rng(11);
  for (PoseConvention c : {PoseConvention::kMatrixM, PoseConvention::kXyzMQuatXyzw}) {
    for (int i = 0; i < 200; ++i) {
      const Transform a_T_b = randomTransform(rng);
      const std::vector<double> values = toValues(c, a_T_b);
      ASSERT_EQ(values.size(), columnNames(c).size()) << conventionName(c);
      expectNear(fromValues(c, values), a_T_b, 1e-9);
      const std::vector<double> again = toValues(c, fromValues(c, values));
      for (std::size_t k = 0; k < values.size(); ++k) EXPECT_NEAR(again[k], values[k], 1e-9);
    }
  }
}

TEST(PoseConvention, MatrixInMetresScalesOnlyTheTranslation) {
  // 90 deg about z, 0.1 m along x, 0.25 m along z.
  const double values[] = {0, -1, 0, 0.1, 1, 0, 0, 0, 0, 0, 1, 0.25, 0, 0, 0, 1};
  const Transform t = fromValues(PoseConvention::kMatrixM, values);
  EXPECT_NEAR((t.translation() - Vector3(100, 0, 250)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(toValues(PoseConvention::kMatrix, t)[3], 100.0, 1e-12);
  EXPECT_NEAR(toValues(PoseConvention::kMatrixM, t)[3], 0.1, 1e-15);
  EXPECT_EQ(columnNames(PoseConvention::kMatrixM), columnNames(PoseConvention::kMatrix));
  double scaled[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_THROW(fromValues(PoseConvention::kMatrixM, scaled), std::invalid_argument);
}

TEST(PoseConvention, RosQuaternionIsWLastAndMetres) {
  // qz = qw = sin(45 deg): 90 deg about z; 0.1 m along x is 100 mm.
  const double s = std::sqrt(0.5);
  const double values[] = {0.1, 0.2, -0.3, 0, 0, s, s};
  const Transform t = fromValues(PoseConvention::kXyzMQuatXyzw, values);
  EXPECT_NEAR((t.translation() - Vector3(100, 200, -300)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
  const std::vector<double> back = toValues(PoseConvention::kXyzMQuatXyzw, t);
  const std::vector<double> expected = {0.1, 0.2, -0.3, 0, 0, s, s};
  for (std::size_t k = 0; k < expected.size(); ++k) EXPECT_NEAR(back[k], expected[k], 1e-12);
  // The same rotation in ABB's order puts w first.
  const std::vector<double> abb = toValues(PoseConvention::kXyzMmQuatWxyz, t);
  EXPECT_NEAR(abb[0], 100.0, 1e-12);
  EXPECT_NEAR(abb[3], s, 1e-12);
  EXPECT_NEAR(abb[6], s, 1e-12);
  const std::vector<std::string> names = {"x", "y", "z", "qx", "qy", "qz", "qw"};
  EXPECT_EQ(columnNames(PoseConvention::kXyzMQuatXyzw), names);
}

TEST(PoseConvention, RosQuaternionNearUnitIsNormalisedFarIsRefused) {
  const double near_unit[] = {0, 0, 0, 0, 0, 0.7075, 0.7075};  // norm 1.0006
  const Transform t = fromValues(PoseConvention::kXyzMQuatXyzw, near_unit);
  EXPECT_NEAR((t.linear().transpose() * t.linear() - Matrix3::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
  const double far[] = {0, 0, 0, 0, 0, 0.5, 0.5};
  try {
    fromValues(PoseConvention::kXyzMQuatXyzw, far);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("xyz_m_quat_xyzw: quaternion norm is 0.707"),
              std::string::npos)
        << e.what();
  }
}

TEST(PoseConvention, WrongCountAndNonRigidMatrixAreRejected) {
  const double five[] = {1, 2, 3, 4, 5};
  EXPECT_THROW(fromValues(PoseConvention::kXyzMmRpyDeg, five), std::invalid_argument);
  double scaled[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_THROW(fromValues(PoseConvention::kMatrix, scaled), std::invalid_argument);
  const double nan_pose[] = {1, 2, std::nan(""), 0, 0, 0};
  EXPECT_THROW(fromValues(PoseConvention::kXyzMmRpyDeg, nan_pose), std::invalid_argument);
}

// The research report's equation (4), in the passive form it prints, is the inverse of the active
// pose with the same angles, the translation given along the new frame's axes.
TEST(ReportPose, PrintedPassiveProductIsInverseOfActivePose) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(-179.0, 179.0);
  std::uniform_real_distribution<double> pitch(-89.0, 89.0);
  std::uniform_real_distribution<double> t(-1000.0, 1000.0);
  for (int i = 0; i < 200; ++i) {
    const ReportPose pose{t(rng), t(rng), t(rng), angle(rng), pitch(rng), angle(rng)};
    const Transform a_T_b = fromReportPose(pose);
    EXPECT_LT((reportPassiveMatrix(pose) * a_T_b.matrix() - Matrix4::Identity()).norm(), 1e-9);
    const ReportPose back = toReportPose(a_T_b);
    EXPECT_NEAR(back.tx_mm, pose.tx_mm, 1e-8);
    EXPECT_NEAR(back.ty_mm, pose.ty_mm, 1e-8);
    EXPECT_NEAR(back.tz_mm, pose.tz_mm, 1e-8);
    EXPECT_NEAR(back.phi_deg, pose.phi_deg, 1e-8);
    EXPECT_NEAR(back.theta_deg, pose.theta_deg, 1e-8);
    EXPECT_NEAR(back.psi_deg, pose.psi_deg, 1e-8);
  }
}

TEST(ReportPose, AnglesAreTheRpyOfTheActivePose) {
  const ReportPose pose{0, 0, 0, 179.92, 0.0002, 90.004};  // Table 1's target orientation
  const XyzRpy rpy = toXyzMmRpyDeg(fromReportPose(pose));
  EXPECT_NEAR(rpy.roll_deg, 179.92, 1e-9);
  EXPECT_NEAR(rpy.pitch_deg, 0.0002, 1e-9);
  EXPECT_NEAR(rpy.yaw_deg, 90.004, 1e-9);
}

TEST(ReportPose, PassiveRotationMatchesPrintedEntries) {
  // Rx(phi) as printed: [[1,0,0],[0,c,s],[0,-s,c]]: a point on B's y axis (0,1,0) in A is seen in B
  // at (0, cos phi, -sin phi).
  const Matrix4 g = reportPassiveMatrix({0, 0, 0, 30, 0, 0});
  EXPECT_NEAR(g(1, 2), std::sin(degToRad(30)), 1e-12);
  EXPECT_NEAR(g(2, 1), -std::sin(degToRad(30)), 1e-12);
  const Matrix4 tz = reportPassiveMatrix({5, 6, 7, 0, 0, 0});
  EXPECT_DOUBLE_EQ(tz(0, 3), -5);
  EXPECT_DOUBLE_EQ(tz(2, 3), -7);
}

}  // namespace
}  // namespace pickcell::geometry
