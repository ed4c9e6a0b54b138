#include <gtest/gtest.h>

#include "geometry/transform.hpp"

namespace pickcell::geometry {
namespace {

TEST(Transform, FrameNamedChainComposes) {
  const Transform base_T_camera = makeTransform(rotZ(degToRad(90)), Vector3(1000, 0, 500));
  const Transform camera_T_work = makeTransform(rotX(degToRad(180)), Vector3(0, 0, 800));
  const Vector3 p_work(10, 0, 0);
  const Vector3 p_base = (base_T_camera * camera_T_work) * p_work;
  // In camera: (10, 0, 800); in base: Rz(90)*(10,0,800) + (1000,0,500) = (1000, 10, 1300).
  EXPECT_NEAR((p_base - Vector3(1000, 10, 1300)).norm(), 0.0, 1e-9);
}

TEST(Transform, MatrixValidation) {
  Matrix4 m = makeTransform(rotY(0.3), Vector3(1, 2, 3)).matrix();
  EXPECT_NO_THROW(transformFromMatrix(m));
  m(0, 0) *= 1.01;
  EXPECT_THROW(transformFromMatrix(m), std::invalid_argument);
  Matrix4 mirror = Matrix4::Identity();
  mirror(2, 2) = -1;
  EXPECT_THROW(transformFromMatrix(mirror), std::invalid_argument);
}

TEST(Transform, DistancesBetweenPoses) {
  const Transform a = makeTransform(Matrix3::Identity(), Vector3(0, 0, 0));
  const Transform b = makeTransform(rotZ(degToRad(2.5)), Vector3(3, 4, 0));
  EXPECT_NEAR(translationDistance(a, b), 5.0, 1e-12);
  EXPECT_NEAR(rotationAngleDeg(a, b), 2.5, 1e-9);
}

}  // namespace
}  // namespace pickcell::geometry
