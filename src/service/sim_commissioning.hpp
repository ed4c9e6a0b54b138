// pickcell-sim-plc --commission: the robot program of a commissioning, played against pickcelld
// on the simulated cell (camera.sim.flange_target: the board on the simulated robot's flange),
// one printed line per step:
//
//   clear_samples    a new capture set
//   capture_sample   N times: read next_pose_*, move the robot there (write it to robot_*) and
//                    capture; a pose where the board is not found is skipped (the daemon then
//                    suggests another); stops early when next_pose_index reads 65535
//   solve            poll solve_state until done; the verdict and calib_*
//   accept           only an ok verdict (otherwise stop with the verdict's advice)
//   check_pose       at 3 of the captured poses: check_error_* and drift_warning
//   teach_grasp      the first job's true grasp (simulatedSetpoints) for the next work frame
//   locate_and_pick  --cycles picks against the truth, as without --commission
//   calibration      <state_directory>/calibration.yaml beside camera.sim.base_T_camera
//
// Exit code (sim_plc.hpp): ok when every step succeeded and the accepted base_T_camera is within
// --max-calibration-error-mm/-deg of the truth; failed otherwise; usage for a configuration that
// is not a simulated cell with a commissioning plan; link lost when the service stops answering.
#pragma once

#include <ostream>

#include "service/sim_plc.hpp"

namespace pickcell::service {

/// Runs the commissioning program on the cell `options.config` describes; returns the exit code.
/// Messages about failures to run at all go to `err`.
int runSimCommissioning(const SimPlcOptions& options, std::ostream& out, std::ostream& err);

}  // namespace pickcell::service
