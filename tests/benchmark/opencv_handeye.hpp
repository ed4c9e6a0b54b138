// OpenCV 4.6's hand-eye solvers, called as an integrator would for an eye-to-hand cell, as the
// benchmark's reference point.
#pragma once

#include <string>
#include <vector>

#include "geometry/transform.hpp"

namespace pickcell::bench {

enum class OpenCvMethod { kTsai, kPark, kHoraud, kAndreff, kDaniilidis, kShah, kLi };

std::vector<OpenCvMethod> allOpenCvMethods();
std::string openCvMethodName(OpenCvMethod method);

struct OpenCvHandEye {
  geometry::Transform base_T_camera = geometry::Transform::Identity();
  geometry::Transform flange_T_target = geometry::Transform::Identity();
};

/// Eye-to-hand calibration from recorded flange poses and per-view target poses (from PnP or
/// calibrateCamera), by one of OpenCV's methods. calibrateHandEye gets the eye-to-hand inversion
/// (flange_T_base as "gripper2base", output "cam2gripper" = base_T_camera) and flange_T_target is
/// the average over the views of inverse(base_T_flange) * base_T_camera * camera_T_target;
/// calibrateRobotWorldHandEye gets OpenCV's "gripper" = our base, "base" = our flange, "world" =
/// our target, and returns both transforms.
OpenCvHandEye calibrateWithOpenCv(OpenCvMethod method,
                                  const std::vector<geometry::Transform>& base_T_flange,
                                  const std::vector<geometry::Transform>& camera_T_target);

/// Chordal L2 mean of rotations (SVD projection of the summed matrices) and mean translation.
geometry::Transform averageTransforms(const std::vector<geometry::Transform>& transforms);

}  // namespace pickcell::bench
