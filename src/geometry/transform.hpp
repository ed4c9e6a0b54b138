// Rigid transforms with named frames.
//
// Convention, used everywhere in pickcell: a variable `a_T_b` is the pose of frame b expressed in
// frame a, i.e. it maps coordinates of a point in b into coordinates in a (p_a = a_T_b * p_b). They
// chain like the frame names read: a_T_c = a_T_b * b_T_c. Translations are in millimetres unless a
// function name says otherwise.
#pragma once

#include <Eigen/Geometry>

namespace pickcell::geometry {

using Transform = Eigen::Isometry3d;
using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
using Matrix4 = Eigen::Matrix4d;

/// Elementary active rotations about the x, y, z axes (angle in radians).
Matrix3 rotX(double angle_rad);
Matrix3 rotY(double angle_rad);
Matrix3 rotZ(double angle_rad);

/// Builds a transform from a rotation and a translation (mm).
Transform makeTransform(const Matrix3& rotation, const Vector3& translation_mm);

/// The transform whose matrix is `m`. Throws std::invalid_argument if `m` is not rigid (rotation
/// block not orthonormal within `tolerance`, or last row not [0 0 0 1]).
Transform transformFromMatrix(const Matrix4& m, double tolerance = 1e-6);

/// Re-orthonormalises the rotation block (nearest rotation by SVD); for matrices read from text.
Transform orthonormalised(const Matrix4& m);

/// Rotation vector (axis times angle, radians; Rodrigues) of a rotation matrix, angle in [0, pi].
Vector3 rotationVector(const Matrix3& rotation);
/// The rotation matrix of a rotation vector (axis times angle, radians); identity for |v| ~ 0.
Matrix3 fromRotationVector(const Vector3& rotation_vector);

/// Angle of the rotation between two transforms, in degrees.
double rotationAngleDeg(const Transform& a, const Transform& b);

/// Distance between the origins of two transforms, in the translation unit (mm).
double translationDistance(const Transform& a, const Transform& b);

constexpr double kPi = 3.14159265358979323846;
constexpr double degToRad(double deg) {
  return deg * kPi / 180.0;
}
constexpr double radToDeg(double rad) {
  return rad * 180.0 / kPi;
}

}  // namespace pickcell::geometry
