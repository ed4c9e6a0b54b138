#include "calibration/verify.hpp"

#include <algorithm>
#include <cmath>

#include "geometry/pose_convention.hpp"

namespace pickcell::calibration {
namespace {

// An angle difference into [-180, 180).
double wrapDeg(double deg) {
  double w = std::fmod(deg + 180.0, 360.0);
  if (w < 0) w += 360.0;
  return w - 180.0;
}

// The components in a fixed order, for the statistics.
constexpr int kComponents = 8;
double& component(PoseError& e, int i) {
  double* fields[kComponents] = {&e.x_mm,      &e.y_mm,    &e.z_mm,        &e.roll_deg,
                                 &e.pitch_deg, &e.yaw_deg, &e.position_mm, &e.rotation_deg};
  return *fields[i];
}

}  // namespace

geometry::Transform predictBaseTFlange(Mount mount, const geometry::Transform& robot_T_camera,
                                       const geometry::Transform& robot_T_target,
                                       const geometry::Transform& camera_T_target) {
  if (mount == Mount::kEyeToHand) {
    const geometry::Transform& base_T_camera = robot_T_camera;
    const geometry::Transform& flange_T_target = robot_T_target;
    return base_T_camera * camera_T_target * flange_T_target.inverse();
  }
  const geometry::Transform& flange_T_camera = robot_T_camera;
  const geometry::Transform& base_T_target = robot_T_target;
  return base_T_target * camera_T_target.inverse() * flange_T_camera.inverse();
}

PoseError poseError(const geometry::Transform& recorded, const geometry::Transform& predicted) {
  const geometry::XyzRpy r = geometry::toXyzMmRpyDeg(recorded);
  const geometry::XyzRpy p = geometry::toXyzMmRpyDeg(predicted);
  PoseError e;
  e.x_mm = p.x_mm - r.x_mm;
  e.y_mm = p.y_mm - r.y_mm;
  e.z_mm = p.z_mm - r.z_mm;
  e.roll_deg = wrapDeg(p.roll_deg - r.roll_deg);
  e.pitch_deg = wrapDeg(p.pitch_deg - r.pitch_deg);
  e.yaw_deg = wrapDeg(p.yaw_deg - r.yaw_deg);
  e.position_mm = geometry::translationDistance(recorded, predicted);
  e.rotation_deg = geometry::rotationAngleDeg(recorded, predicted);
  return e;
}

ErrorStats summarise(const std::vector<PoseError>& errors) {
  ErrorStats stats;
  stats.count = static_cast<int>(errors.size());
  if (errors.empty()) return stats;
  for (PoseError e : errors) {
    for (int i = 0; i < kComponents; ++i) {
      const double v = component(e, i);
      component(stats.max_abs, i) = std::max(component(stats.max_abs, i), std::abs(v));
      component(stats.rms, i) += v * v;
    }
  }
  for (int i = 0; i < kComponents; ++i) {
    component(stats.rms, i) = std::sqrt(component(stats.rms, i) / stats.count);
  }
  return stats;
}

void finishReport(VerifyReport& report) {
  std::vector<PoseError> errors;
  for (const auto& s : report.samples) {
    if (s.ok) errors.push_back(s.error);
  }
  report.stats = summarise(errors);
}

}  // namespace pickcell::calibration
