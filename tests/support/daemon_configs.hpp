// A small valid pickcelld configuration (a simulated camera, one job) that tests extend or edit one
// key at a time.
#pragma once

#include <string>

namespace pickcell::testing {

inline std::string minimalDaemonConfig() {
  return R"(camera:
  driver: sim
  sim:
    camera: {width: 640, height: 480, fx: 800, fy: 800, cx: 320, cy: 240, calibrated: true}
    target: {type: circles_asymmetric, rows: 5, cols: 4, spacing_mm: 15, diameter_mm: 8}
    camera_T_target: {x: -50, y: -30, z: 600}
jobs:
  - id: 1
    target: {type: circles_asymmetric, rows: 5, cols: 4, spacing_mm: 15, diameter_mm: 8}
    work_T_flange: {x: 0, y: 0, z: -100}
)";
}

}  // namespace pickcell::testing
