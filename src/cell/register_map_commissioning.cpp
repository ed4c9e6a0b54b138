// The commissioning part of the register map: the command code table, the commissioning block
// (300..332) and the calib_verdict table. Kept apart from register_map.cpp, which holds the pick
// interface every cell uses.
#include <string>

#include "calibration/verdict.hpp"
#include "cell/register_map.hpp"

namespace pickcell::cell {

std::string_view commandName(Command command) {
  switch (command) {
    case Command::kNone:
      return "none";
    case Command::kLocateAndPick:
      return "locate_and_pick";
    case Command::kCaptureSample:
      return "capture_sample";
    case Command::kSolve:
      return "solve";
    case Command::kAccept:
      return "accept";
    case Command::kRollback:
      return "rollback";
    case Command::kCheckPose:
      return "check_pose";
    case Command::kTeachGrasp:
      return "teach_grasp";
    case Command::kClearSamples:
      return "clear_samples";
    case Command::kAcceptOverride:
      return "accept_override";
  }
  return "unknown";
}

std::string_view commandDescription(Command command) {
  switch (command) {
    case Command::kNone:
      return "No operation; answered unknown_command.";
    case Command::kLocateAndPick:
      return "Locate the job's work target, answer the flange setpoint (fixed).";
    case Command::kCaptureSample:
      return "With the flange board in view and robot_* the flange pose at standstill: detect "
             "the board and add the image and pose to the capture set (calib_sample_count).";
    case Command::kSolve:
      return "Start calibrating the capture set in the background; answered at once. Poll "
             "solve_state until 2 (done), then read calib_*. Activates nothing.";
    case Command::kAccept:
      return "Make the last solved calibration the active one (saved; survives a restart). "
             "Refused unless calib_verdict is ok (job is not read; see accept_override).";
    case Command::kRollback:
      return "Make the calibration that was active before the last accept active again (the "
             "configuration's own one too: calibration_source 1).";
    case Command::kCheckPose:
      return "With the flange board in view: predict the flange pose from the image and the "
             "active calibration, compare with robot_* (check_error_*, drift_warning).";
    case Command::kTeachGrasp:
      return "With the job's work piece in view and the flange at the grasp pose (robot_*): "
             "learn and save the job's work_T_flange; used from the next pick.";
    case Command::kClearSamples:
      return "Start a new, empty capture set; the old one is kept under the state directory.";
    case Command::kAcceptOverride:
      return "Accept even though calib_verdict is not ok: like accept, but the verdict is not "
             "checked. Still refused when the last solve found no solution.";
  }
  return "";
}

std::vector<Command> allCommands() {
  std::vector<Command> commands;
  for (std::uint16_t c = 1; c <= static_cast<std::uint16_t>(Command::kAcceptOverride); ++c) {
    commands.push_back(static_cast<Command>(c));
  }
  return commands;
}

std::optional<Command> knownCommand(std::uint16_t code) {
  for (const Command command : allCommands()) {
    if (static_cast<std::uint16_t>(command) == code) return command;
  }
  return std::nullopt;
}

namespace internal {

std::vector<RegisterInfo> commissioningRegisters(const RegisterMapOptions& options) {
  using A = Access;
  std::vector<RegisterInfo> map = {
      u16("calib_sample_count", reg::kSampleCount, A::kRead, "",
          "Samples in the current capture set."),
      u16("solve_state", reg::kSolveState, A::kRead, "",
          "0 no solve yet, 1 solve running, 2 last solve done (calib_* hold its result)."),
      u16("solve_count", reg::kSolveCount, A::kRead, "",
          "Increments when a solve ends (wraps); a change tells the PLC a new result is there."),
      u16("calib_verdict", reg::kCalibVerdict, A::kRead, "",
          "Verdict of the last solve, see the verdict table; 65535 none (no solve yet, or one "
          "is running: then every calib_* reads none, counts and values 0)."),
      u16("calib_outliers", reg::kCalibOutliers, A::kRead, "",
          "Samples the last solve excluded as inconsistent with the others."),
      u16("calib_samples_used", reg::kCalibSamplesUsed, A::kRead, "",
          "Samples in the last solve's solution; 0 when it found none."),
      real("calib_rms_px", reg::kCalibRms, A::kRead, "px",
           "Reprojection RMS of the last solve over its inliers."),
      real("calib_sigma_mm", reg::kCalibSigmaMm, A::kRead, "mm",
           "Largest per-axis 1 sigma of the solved base_T_camera position."),
      real("calib_sigma_deg", reg::kCalibSigmaDeg, A::kRead, "deg",
           "Largest per-axis 1 sigma of the solved base_T_camera rotation."),
      real("calib_predicted_error_mm", reg::kCalibPredictedError, A::kRead, "mm",
           "Predicted largest 1-sigma pick position error over the configured workspace."),
      u16("calibration_source", reg::kCalibrationSource, A::kRead, "",
          "Active calibration: 0 none, 1 the configuration's file (also after a rollback to "
          "it), 2 accepted by commissioning."),
      u16("drift_warning", reg::kDriftWarning, A::kRead, "",
          "1 when the last check_pose exceeded commissioning.drift_warning_mm or _deg; 0 after "
          "a check_pose that failed."),
      real("check_error_mm", reg::kCheckErrorMm, A::kRead, "mm",
           "Last check_pose: distance between predicted and robot_* flange positions; -1 when "
           "the last check_pose failed or none was made since start."),
      real("check_error_deg", reg::kCheckErrorDeg, A::kRead, "deg",
           "Last check_pose: rotation angle between predicted and robot_* flange poses; -1 when "
           "the last check_pose failed or none was made since start."),
      u16("next_pose_index", reg::kNextPoseIndex, A::kRead, "",
          "Index in the pose plan of the suggested next capture pose; 65535 none."),
  };
  const std::string convention(conventionName(options.pose_convention));
  const auto fields = poseFields(options.pose_convention);
  for (int i = 0; i < reg::kPoseValues; ++i) {
    map.push_back(real("next_pose_" + fields[i].name, reg::kNextPose + 2 * i, A::kRead,
                       fields[i].unit,
                       "Suggested next capture flange pose, " + fields[i].name + " (" +
                           convention + "); 0 when next_pose_index is 65535."));
  }
  return map;
}

}  // namespace internal

void writeCommandCodes(std::ostream& out, RegisterFormat format) {
  internal::writeHeader(out, format, {"code", "name", "description"});
  for (const Command command : allCommands()) {
    internal::writeRow(out, format,
                       {std::to_string(static_cast<std::uint16_t>(command)),
                        std::string(commandName(command)),
                        std::string(commandDescription(command))});
  }
}

void writeVerdictCodes(std::ostream& out, RegisterFormat format) {
  internal::writeHeader(out, format, {"code", "name", "what to do"});
  for (const calibration::Verdict verdict : calibration::allVerdicts()) {
    internal::writeRow(out, format,
                       {std::to_string(static_cast<std::uint16_t>(verdict)),
                        std::string(calibration::verdictName(verdict)),
                        std::string(calibration::verdictAdvice(verdict))});
  }
}

}  // namespace pickcell::cell
