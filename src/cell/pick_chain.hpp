// The hand target of the research report on articulated-robot picking, its eq. (3):
//
//   G_RH = G_RC G_CW G_WH,  i.e.  base_T_flange = base_T_camera * camera_T_work * work_T_flange
//
// base_T_camera from the eye-to-hand calibration, camera_T_work from PnP on one image of the work
// target, work_T_flange the job's grasp. The one place this chain is written; the pick cycle, the
// daemon's simulated truth and its log all use it.
#pragma once

#include "geometry/transform.hpp"

namespace pickcell::cell {

/// The flange target in the robot base frame (mm), the report's eq. (3).
inline geometry::Transform flangeTarget(const geometry::Transform& base_T_camera,
                                        const geometry::Transform& camera_T_work,
                                        const geometry::Transform& work_T_flange) {
  return base_T_camera * camera_T_work * work_T_flange;
}

}  // namespace pickcell::cell
