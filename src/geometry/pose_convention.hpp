// Named pose conventions: how robot controllers and libraries write a pose as numbers.
//
// Every convention describes the same thing, the active transform a_T_b (pose of b in a); they
// differ in units and in how the rotation is written. The CSV columns of each are given by
// columnNames().
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "geometry/transform.hpp"

namespace pickcell::geometry {

enum class PoseConvention {
  /// x, y, z in mm; roll, pitch, yaw in degrees with R = Rz(yaw) * Ry(pitch) * Rx(roll).
  /// The matrix of Fanuc W/P/R, Yaskawa Rx/Ry/Rz and KUKA A/B/C (A = yaw, B = pitch, C = roll).
  kXyzMmRpyDeg,
  /// x, y, z in m; rx, ry, rz a rotation vector (axis times angle, radians): Universal Robots.
  kXyzMRotvecRad,
  /// x, y, z in mm; q1..q4 a unit quaternion w, x, y, z: ABB.
  kXyzMmQuatWxyz,
  /// tx, ty, tz in m; tux, tuy, tuz theta-u (axis times angle, radians): ViSP's vpPoseVector.
  kXyzMThetau,
  /// 16 numbers, the 4x4 homogeneous matrix row-major, translation in mm.
  kMatrix,
  /// 16 numbers, the 4x4 homogeneous matrix row-major, translation in m: MATLAB and many research
  /// data sets. Same columns m00..m33 as kMatrix.
  kMatrixM,
  /// x, y, z in m; qx, qy, qz, qw a unit quaternion, w last: ROS tf / geometry_msgs order. Same
  /// column names as kXyzMmQuatWxyz in another order.
  kXyzMQuatXyzw,
};
// The two metre conventions above share their CSV column names with an mm convention (matrix_m
// with matrix, xyz_m_quat_xyzw with xyz_mm_quat_wxyz). CSV columns are found by name in any order,
// so a header cannot tell such a pair apart: a header is taken for the mm convention (listed
// first in allPoseConventions()) and the metre one is chosen with pose_format in dataset.yaml.

/// The name used in files and on the command line, e.g. "xyz_mm_rpy_deg".
std::string_view conventionName(PoseConvention convention);
/// Parses a name written by conventionName(); nullopt for an unknown name.
std::optional<PoseConvention> parsePoseConvention(std::string_view name);
/// All conventions, for listing the accepted names in error messages.
std::span<const PoseConvention> allPoseConventions();

/// The column names of the convention in a CSV header, e.g. x,y,z,roll,pitch,yaw.
std::vector<std::string> columnNames(PoseConvention convention);

/// Converts numbers in the convention into a transform (mm). Throws std::invalid_argument with the
/// reason when the count is wrong, a number is not finite, a quaternion is far from unit norm or a
/// matrix is not rigid.
Transform fromValues(PoseConvention convention, std::span<const double> values);
/// Converts a transform (mm) into the convention's numbers. Angles come out in (-180, 180] deg /
/// (-pi, pi] rad; quaternions with w >= 0.
std::vector<double> toValues(PoseConvention convention, const Transform& a_T_b);

/// xyz_mm_rpy_deg as a struct, the convention of the project's own files.
struct XyzRpy {
  double x_mm = 0, y_mm = 0, z_mm = 0;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
};
Transform fromXyzMmRpyDeg(const XyzRpy& pose);
/// At pitch = +-90 deg (gimbal lock) roll is set to 0 and the whole rotation goes into yaw.
XyzRpy toXyzMmRpyDeg(const Transform& a_T_b);

/// The research report this project follows ("Picking automation with an articulated robot", an
/// applied-research report on vision-guided picking; its eq. (3), (4) and Table 1 shape pickcell's
/// pick chain, pose convention and accuracy check) writes poses as its equation (4): G_AB =
/// T(Tx,Ty,Tz) Rx(phi) Ry(theta) Rz(psi), each factor in the passive (coordinate-transform) form
/// the report prints. G_AB maps coordinates in A to coordinates in B, so G_AB = inverse(a_T_b); its
/// angles are roll = phi, pitch = theta, yaw = psi of the z-y'-x'' sequence, and its translation is
/// the origin of B along B's own axes.
struct ReportPose {
  double tx_mm = 0, ty_mm = 0, tz_mm = 0;
  double phi_deg = 0, theta_deg = 0, psi_deg = 0;
};
/// The 4x4 matrix G_AB, multiplied out factor by factor as printed in the report.
Matrix4 reportPassiveMatrix(const ReportPose& pose);
/// The active transform a_T_b that the report's pose describes.
Transform fromReportPose(const ReportPose& pose);
ReportPose toReportPose(const Transform& a_T_b);

}  // namespace pickcell::geometry
