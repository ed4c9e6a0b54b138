#include "geometry/pose_convention.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace pickcell::geometry {
namespace {

constexpr std::array kConventions = {PoseConvention::kXyzMmRpyDeg,   PoseConvention::kXyzMRotvecRad,
                                     PoseConvention::kXyzMmQuatWxyz, PoseConvention::kXyzMThetau,
                                     PoseConvention::kMatrix,        PoseConvention::kMatrixM,
                                     PoseConvention::kXyzMQuatXyzw};

std::size_t valueCount(PoseConvention c) {
  switch (c) {
    case PoseConvention::kXyzMmQuatWxyz:
    case PoseConvention::kXyzMQuatXyzw:
      return 7;
    case PoseConvention::kMatrix:
    case PoseConvention::kMatrixM:
      return 16;
    default:
      return 6;
  }
}

double wrapDeg(double deg) {
  double w = std::remainder(deg, 360.0);
  if (w <= -180.0) w += 360.0;
  return w;
}

std::vector<std::string> matrixColumnNames() {
  std::vector<std::string> names;
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col)
      names.push_back("m" + std::to_string(r) + std::to_string(col));
  }
  return names;
}

// A unit quaternion from the numbers given: normalised when its norm is within 0.001 of 1.
Matrix3 rotationOfQuaternion(PoseConvention c, double w, double x, double y, double z) {
  Eigen::Quaterniond q(w, x, y, z);
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > 1e-3) {
    std::ostringstream msg;
    msg << conventionName(c) << ": quaternion norm is " << norm << ", expected 1 (within 0.001)";
    throw std::invalid_argument(msg.str());
  }
  q.normalize();
  return q.toRotationMatrix();
}

// The 16 numbers row-major; translation multiplied by `scale` to mm.
Transform transformOfMatrix(std::span<const double> v, double scale) {
  Matrix4 m;
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col) m(r, col) = v[static_cast<std::size_t>(r * 4 + col)];
  }
  Transform a_T_b = transformFromMatrix(m, 1e-4);
  a_T_b.translation() *= scale;
  return a_T_b;
}

std::vector<double> matrixValues(const Transform& a_T_b, double scale) {
  Matrix4 m = a_T_b.matrix();
  m.block<3, 1>(0, 3) *= scale;
  std::vector<double> out;
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col) out.push_back(m(r, col));
  }
  return out;
}

Eigen::Quaterniond positiveW(const Matrix3& r) {
  Eigen::Quaterniond q(r);
  if (q.w() < 0) q.coeffs() *= -1.0;
  return q;
}

}  // namespace

std::string_view conventionName(PoseConvention c) {
  switch (c) {
    case PoseConvention::kXyzMmRpyDeg:
      return "xyz_mm_rpy_deg";
    case PoseConvention::kXyzMRotvecRad:
      return "xyz_m_rotvec_rad";
    case PoseConvention::kXyzMmQuatWxyz:
      return "xyz_mm_quat_wxyz";
    case PoseConvention::kXyzMThetau:
      return "xyz_m_thetau";
    case PoseConvention::kMatrix:
      return "matrix";
    case PoseConvention::kMatrixM:
      return "matrix_m";
    case PoseConvention::kXyzMQuatXyzw:
      return "xyz_m_quat_xyzw";
  }
  return "unknown";
}

std::optional<PoseConvention> parsePoseConvention(std::string_view name) {
  for (auto c : kConventions) {
    if (conventionName(c) == name) return c;
  }
  return std::nullopt;
}

std::span<const PoseConvention> allPoseConventions() {
  return kConventions;
}

std::vector<std::string> columnNames(PoseConvention c) {
  switch (c) {
    case PoseConvention::kXyzMmRpyDeg:
      return {"x", "y", "z", "roll", "pitch", "yaw"};
    case PoseConvention::kXyzMRotvecRad:
      return {"x", "y", "z", "rx", "ry", "rz"};
    case PoseConvention::kXyzMmQuatWxyz:
      return {"x", "y", "z", "qw", "qx", "qy", "qz"};
    case PoseConvention::kXyzMThetau:
      return {"tx", "ty", "tz", "tux", "tuy", "tuz"};
    case PoseConvention::kXyzMQuatXyzw:
      return {"x", "y", "z", "qx", "qy", "qz", "qw"};
    case PoseConvention::kMatrix:
    case PoseConvention::kMatrixM:
      return matrixColumnNames();
  }
  return {};
}

Transform fromValues(PoseConvention c, std::span<const double> v) {
  if (v.size() != valueCount(c)) {
    std::ostringstream msg;
    msg << conventionName(c) << " needs " << valueCount(c) << " numbers, got " << v.size();
    throw std::invalid_argument(msg.str());
  }
  for (double x : v) {
    if (!std::isfinite(x)) {
      throw std::invalid_argument(std::string(conventionName(c)) + ": a value is not finite");
    }
  }
  switch (c) {
    case PoseConvention::kXyzMmRpyDeg:
      return fromXyzMmRpyDeg({v[0], v[1], v[2], v[3], v[4], v[5]});
    case PoseConvention::kXyzMRotvecRad:
    case PoseConvention::kXyzMThetau:
      return makeTransform(fromRotationVector(Vector3(v[3], v[4], v[5])),
                           Vector3(v[0], v[1], v[2]) * 1000.0);
    case PoseConvention::kXyzMmQuatWxyz:
      return makeTransform(rotationOfQuaternion(c, v[3], v[4], v[5], v[6]),
                           Vector3(v[0], v[1], v[2]));
    case PoseConvention::kXyzMQuatXyzw:
      return makeTransform(rotationOfQuaternion(c, v[6], v[3], v[4], v[5]),
                           Vector3(v[0], v[1], v[2]) * 1000.0);
    case PoseConvention::kMatrix:
      return transformOfMatrix(v, 1.0);
    case PoseConvention::kMatrixM:
      return transformOfMatrix(v, 1000.0);
  }
  throw std::invalid_argument("unknown pose convention");
}

std::vector<double> toValues(PoseConvention c, const Transform& a_T_b) {
  const Vector3 t = a_T_b.translation();
  switch (c) {
    case PoseConvention::kXyzMmRpyDeg: {
      const XyzRpy p = toXyzMmRpyDeg(a_T_b);
      return {p.x_mm, p.y_mm, p.z_mm, p.roll_deg, p.pitch_deg, p.yaw_deg};
    }
    case PoseConvention::kXyzMRotvecRad:
    case PoseConvention::kXyzMThetau: {
      const Vector3 r = rotationVector(a_T_b.linear());
      return {t.x() / 1000.0, t.y() / 1000.0, t.z() / 1000.0, r.x(), r.y(), r.z()};
    }
    case PoseConvention::kXyzMmQuatWxyz: {
      const Eigen::Quaterniond q = positiveW(a_T_b.linear());
      return {t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z()};
    }
    case PoseConvention::kXyzMQuatXyzw: {
      const Eigen::Quaterniond q = positiveW(a_T_b.linear());
      return {t.x() / 1000.0, t.y() / 1000.0, t.z() / 1000.0, q.x(), q.y(), q.z(), q.w()};
    }
    case PoseConvention::kMatrix:
      return matrixValues(a_T_b, 1.0);
    case PoseConvention::kMatrixM:
      return matrixValues(a_T_b, 1e-3);
  }
  return {};
}

Transform fromXyzMmRpyDeg(const XyzRpy& p) {
  const Matrix3 r =
      rotZ(degToRad(p.yaw_deg)) * rotY(degToRad(p.pitch_deg)) * rotX(degToRad(p.roll_deg));
  return makeTransform(r, Vector3(p.x_mm, p.y_mm, p.z_mm));
}

XyzRpy toXyzMmRpyDeg(const Transform& a_T_b) {
  const Matrix3& r = a_T_b.linear();
  XyzRpy p;
  p.x_mm = a_T_b.translation().x();
  p.y_mm = a_T_b.translation().y();
  p.z_mm = a_T_b.translation().z();
  const double cos_pitch = std::hypot(r(0, 0), r(1, 0));
  p.pitch_deg = radToDeg(std::atan2(-r(2, 0), cos_pitch));
  if (cos_pitch > 1e-9) {
    p.roll_deg = radToDeg(std::atan2(r(2, 1), r(2, 2)));
    p.yaw_deg = radToDeg(std::atan2(r(1, 0), r(0, 0)));
  } else {
    // Gimbal lock: only roll -+ yaw is observable; put it all into yaw.
    p.roll_deg = 0.0;
    p.yaw_deg = radToDeg(std::atan2(-r(0, 1), r(1, 1)));
  }
  p.roll_deg = wrapDeg(p.roll_deg);
  p.yaw_deg = wrapDeg(p.yaw_deg);
  return p;
}

Matrix4 reportPassiveMatrix(const ReportPose& p) {
  const double phi = degToRad(p.phi_deg);
  const double theta = degToRad(p.theta_deg);
  const double psi = degToRad(p.psi_deg);
  Matrix4 t = Matrix4::Identity();
  t(0, 3) = -p.tx_mm;
  t(1, 3) = -p.ty_mm;
  t(2, 3) = -p.tz_mm;
  Matrix4 rx = Matrix4::Identity();
  rx(1, 1) = std::cos(phi);
  rx(1, 2) = std::sin(phi);
  rx(2, 1) = -std::sin(phi);
  rx(2, 2) = std::cos(phi);
  Matrix4 ry = Matrix4::Identity();
  ry(0, 0) = std::cos(theta);
  ry(0, 2) = -std::sin(theta);
  ry(2, 0) = std::sin(theta);
  ry(2, 2) = std::cos(theta);
  Matrix4 rz = Matrix4::Identity();
  rz(0, 0) = std::cos(psi);
  rz(0, 1) = std::sin(psi);
  rz(1, 0) = -std::sin(psi);
  rz(1, 1) = std::cos(psi);
  return t * rx * ry * rz;
}

Transform fromReportPose(const ReportPose& p) {
  // a_T_b = inverse(G_AB): the rotation is Rz(psi) Ry(theta) Rx(phi) (active), and the
  // translation, given along B's axes in the report, is rotated into A's axes.
  const Matrix3 r =
      rotZ(degToRad(p.psi_deg)) * rotY(degToRad(p.theta_deg)) * rotX(degToRad(p.phi_deg));
  return makeTransform(r, r * Vector3(p.tx_mm, p.ty_mm, p.tz_mm));
}

ReportPose toReportPose(const Transform& a_T_b) {
  const XyzRpy rpy = toXyzMmRpyDeg(a_T_b);
  const Vector3 t_in_b = a_T_b.linear().transpose() * a_T_b.translation();
  return {t_in_b.x(), t_in_b.y(), t_in_b.z(), rpy.roll_deg, rpy.pitch_deg, rpy.yaw_deg};
}

}  // namespace pickcell::geometry
