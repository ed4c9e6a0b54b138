#include "geometry/transform.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace pickcell::geometry {

Matrix3 rotX(double a) {
  return Eigen::AngleAxisd(a, Vector3::UnitX()).toRotationMatrix();
}
Matrix3 rotY(double a) {
  return Eigen::AngleAxisd(a, Vector3::UnitY()).toRotationMatrix();
}
Matrix3 rotZ(double a) {
  return Eigen::AngleAxisd(a, Vector3::UnitZ()).toRotationMatrix();
}

Transform makeTransform(const Matrix3& rotation, const Vector3& translation_mm) {
  Transform t = Transform::Identity();
  t.linear() = rotation;
  t.translation() = translation_mm;
  return t;
}

Transform transformFromMatrix(const Matrix4& m, double tolerance) {
  const Matrix3 r = m.topLeftCorner<3, 3>();
  const double orthogonality = (r.transpose() * r - Matrix3::Identity()).cwiseAbs().maxCoeff();
  const double last_row = (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff();
  if (!m.allFinite() || orthogonality > tolerance || last_row > tolerance || r.determinant() < 0) {
    std::ostringstream msg;
    msg << "not a rigid transform: rotation block deviates from orthonormal by " << orthogonality
        << " (tolerance " << tolerance << "), determinant " << r.determinant()
        << ", last row deviates from [0 0 0 1] by " << last_row;
    throw std::invalid_argument(msg.str());
  }
  return orthonormalised(m);
}

Transform orthonormalised(const Matrix4& m) {
  Eigen::JacobiSVD<Matrix3> svd(m.topLeftCorner<3, 3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3 r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Matrix3 u = svd.matrixU();
    u.col(2) *= -1.0;
    r = u * svd.matrixV().transpose();
  }
  return makeTransform(r, m.topRightCorner<3, 1>());
}

double rotationAngleDeg(const Transform& a, const Transform& b) {
  const Eigen::AngleAxisd delta(a.linear().transpose() * b.linear());
  return radToDeg(std::abs(delta.angle()));
}

double translationDistance(const Transform& a, const Transform& b) {
  return (a.translation() - b.translation()).norm();
}

Vector3 rotationVector(const Matrix3& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.axis() * angle_axis.angle();
}

Matrix3 fromRotationVector(const Vector3& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle < 1e-15) return Matrix3::Identity();
  return Eigen::AngleAxisd(angle, rotation_vector / angle).toRotationMatrix();
}

}  // namespace pickcell::geometry
