// Where the camera is mounted in a hand-eye cell. It decides which two transforms are constant
// over a calibration set, so the simulator, the solver and the cell all need the same name.
#pragma once

namespace pickcell::geometry {

/// kEyeToHand: the camera is fixed in the cell and the board rides on the flange (base_T_camera
/// and flange_T_target are constant). kEyeInHand: the camera rides on the flange and the board is
/// fixed (flange_T_camera and base_T_target are constant).
enum class Mount { kEyeToHand, kEyeInHand };

}  // namespace pickcell::geometry
