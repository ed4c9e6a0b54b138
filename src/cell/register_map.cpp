#include "cell/register_map.hpp"

#include <algorithm>
#include <string>

#include "io/errors.hpp"

namespace pickcell::cell {
namespace {

using geometry::PoseConvention;

std::string typeName(const RegisterInfo& info, const RegisterMapOptions& options) {
  if (info.type == RegisterType::kUint16) return "uint16";
  const std::string order(wordOrderName(options.word_order));
  return options.encoding == ValueEncoding::kFloat32 ? "float32 " + order : "int32 " + order;
}

std::string unitText(const RegisterInfo& info, const RegisterMapOptions& options) {
  if (info.type == RegisterType::kReal32 && options.encoding == ValueEncoding::kScaledInt32) {
    // One count is a fraction of the unit; say so where the PLC programmer looks.
    const std::string step = info.scaled_step == 1e-6 ? "0.000001" : "0.001";
    return step + " " + info.unit;
  }
  return info.unit;
}

// CSV fields are quoted only when needed (commas or quotes in descriptions).
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

std::string mdField(const std::string& text) {
  std::string escaped;
  for (char c : text) {
    if (c == '|') escaped += '\\';
    escaped += c;
  }
  return escaped;
}

}  // namespace

namespace internal {

void writeRow(std::ostream& out, RegisterFormat format, const std::vector<std::string>& fields) {
  if (format == RegisterFormat::kCsv) {
    for (std::size_t i = 0; i < fields.size(); ++i) out << (i ? "," : "") << csvField(fields[i]);
    out << '\n';
    return;
  }
  out << '|';
  for (const auto& f : fields) out << ' ' << mdField(f) << " |";
  out << '\n';
}

void writeHeader(std::ostream& out, RegisterFormat format, const std::vector<std::string>& names) {
  writeRow(out, format, names);
  if (format == RegisterFormat::kMarkdown) {
    out << '|';
    for (std::size_t i = 0; i < names.size(); ++i) out << " --- |";
    out << '\n';
  }
}

}  // namespace internal

using internal::writeHeader;
using internal::writeRow;

std::string_view cellStateName(CellState state) {
  switch (state) {
    case CellState::kBooting:
      return "booting";
    case CellState::kReady:
      return "ready";
    case CellState::kBusy:
      return "busy";
    case CellState::kFault:
      return "fault";
  }
  return "unknown";
}

std::string_view resultCodeName(ResultCode code) {
  switch (code) {
    case ResultCode::kSuccess:
      return "success";
    case ResultCode::kBusy:
      return "busy";
    case ResultCode::kUnknownCommand:
      return "unknown_command";
    case ResultCode::kUnknownJob:
      return "unknown_job";
    case ResultCode::kTargetNotFound:
      return "target_not_found";
    case ResultCode::kCalibrationMissing:
      return "calibration_missing";
    case ResultCode::kCameraFault:
      return "camera_fault";
    case ResultCode::kOutsideWorkspace:
      return "outside_workspace";
    case ResultCode::kTiltLimit:
      return "tilt_limit";
    case ResultCode::kInvalidRobotPose:
      return "invalid_robot_pose";
    case ResultCode::kPoorDetection:
      return "poor_detection";
    case ResultCode::kNotReady:
      return "not_ready";
    case ResultCode::kTimeout:
      return "timeout";
    case ResultCode::kInternalError:
      return "internal_error";
    case ResultCode::kNothingToAccept:
      return "nothing_to_accept";
    case ResultCode::kVerdictNotOk:
      return "verdict_not_ok";
    case ResultCode::kDuplicatePose:
      return "duplicate_pose";
    case ResultCode::kTooFewSamples:
      return "too_few_samples";
    case ResultCode::kStorageError:
      return "storage_error";
    case ResultCode::kNotConfigured:
      return "not_configured";
    case ResultCode::kPending:
      return "pending";
  }
  return "unknown";
}

std::string_view resultCodeDescription(ResultCode code) {
  switch (code) {
    case ResultCode::kSuccess:
      return "Setpoint registers hold the flange target for this request.";
    case ResultCode::kBusy:
      return "A request arrived while another was running; it was rejected. Wait for state "
             "ready, then send a new request_id.";
    case ResultCode::kUnknownCommand:
      return "The command register holds no known command.";
    case ResultCode::kUnknownJob:
      return "The job register selects no configured work target or grasp.";
    case ResultCode::kTargetNotFound:
      return "The work target was not detected in the camera image.";
    case ResultCode::kCalibrationMissing:
      return "No valid camera-robot calibration is loaded, or it was made for another camera.";
    case ResultCode::kCameraFault:
      return "Image grab failed (timeout, disconnected or misconfigured camera).";
    case ResultCode::kOutsideWorkspace:
      return "The computed setpoint lies outside the configured workspace.";
    case ResultCode::kTiltLimit:
      return "The computed setpoint tilts the tool beyond the configured limit.";
    case ResultCode::kInvalidRobotPose:
      return "The robot_* registers do not form a valid pose (not finite, bad rotation); only "
             "commands that use the robot pose (capture_sample, check_pose, teach_grasp) check it.";
    case ResultCode::kPoorDetection:
      return "The target was found but its fit residual exceeds the configured limit.";
    case ResultCode::kNotReady:
      return "The cell is booting or in fault; see state and fault_code. Reserved: this version "
             "answers with the fault's own code.";
    case ResultCode::kTimeout:
      return "The cycle exceeded its time budget. Reserved: a hung cycle stops the heartbeat "
             "instead.";
    case ResultCode::kInternalError:
      return "Unexpected failure inside pickcelld; see the daemon log.";
    case ResultCode::kNothingToAccept:
      return "accept, accept_override: there is no solution to take (no solve has finished "
             "since the last accept, or the last solve found no solution); rollback: no "
             "calibration was active before the last accept. Nothing was changed.";
    case ResultCode::kVerdictNotOk:
      return "accept refused: calib_verdict is not ok. Record more poses and solve again, or "
             "send accept_override (9) to activate it anyway.";
    case ResultCode::kDuplicatePose:
      return "capture_sample: the robot pose equals one already in the capture set; move the "
             "robot first. Nothing was recorded.";
    case ResultCode::kTooFewSamples:
      return "solve: the capture set has fewer samples than commissioning.min_samples.";
    case ResultCode::kStorageError:
      return "The state directory could not be written (permissions, disk full); see the "
             "daemon log. Nothing was changed.";
    case ResultCode::kNotConfigured:
      return "The command needs the configuration's commissioning section (the board on the "
             "flange, the lens).";
    case ResultCode::kPending:
      return "No valid result: the request is in progress, or no request was made yet. "
             "Never a final answer.";
  }
  return "";
}

std::vector<ResultCode> allResultCodes() {
  std::vector<ResultCode> codes;
  for (std::uint16_t c = 0; c <= static_cast<std::uint16_t>(ResultCode::kNotConfigured); ++c) {
    codes.push_back(static_cast<ResultCode>(c));
  }
  codes.push_back(ResultCode::kPending);
  return codes;
}

std::uint16_t poseConventionCode(PoseConvention convention) {
  switch (convention) {
    case PoseConvention::kXyzMmRpyDeg:
      return 0;
    case PoseConvention::kXyzMRotvecRad:
      return 1;
    case PoseConvention::kXyzMmQuatWxyz:
      return 2;
    case PoseConvention::kXyzMThetau:
      return 3;
    case PoseConvention::kMatrix:
      return 4;
    // Not 6 values, so validate() refuses them for the registers; the codes only stay unique.
    case PoseConvention::kMatrixM:
      return 5;
    case PoseConvention::kXyzMQuatXyzw:
      return 6;
  }
  return 0xFFFF;
}

void validate(const RegisterMapOptions& options) {
  if (poseFields(options.pose_convention).size() != reg::kPoseValues) {
    throw InputError("", 0, "modbus.pose_convention",
                     "pose convention '" + std::string(conventionName(options.pose_convention)) +
                         "' does not have 6 values; the register map carries x, y, z and three "
                         "rotation values: use xyz_mm_rpy_deg, xyz_m_rotvec_rad or xyz_m_thetau");
  }
  if (options.heartbeat_period_ms == 0) {
    throw InputError("", 0, "modbus.heartbeat_period_ms",
                     "heartbeat period is 0; expected a period of 1 to 65535 ms");
  }
}

double scaledStep(std::string_view unit) {
  return (unit == "m" || unit == "rad") ? 1e-6 : 1e-3;
}

std::vector<PoseField> poseFields(PoseConvention convention) {
  std::vector<PoseField> fields;
  const auto names = geometry::columnNames(convention);
  if (names.size() != reg::kPoseValues) return fields;
  const bool metric_si = convention != PoseConvention::kXyzMmRpyDeg;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const char* unit = i < 3 ? (metric_si ? "m" : "mm") : (metric_si ? "rad" : "deg");
    fields.push_back({names[i], unit});
  }
  return fields;
}

namespace internal {

RegisterInfo u16(std::string name, std::uint16_t address, Access access, std::string unit,
                 std::string description) {
  return RegisterInfo{std::move(name), address,         1, RegisterType::kUint16,
                      access,          std::move(unit), 0, std::move(description)};
}

RegisterInfo real(std::string name, std::uint16_t address, Access access, std::string unit,
                  std::string description) {
  const double step = scaledStep(unit);
  return RegisterInfo{std::move(name), address,         2,    RegisterType::kReal32,
                      access,          std::move(unit), step, std::move(description)};
}

}  // namespace internal

namespace {

using internal::real;
using internal::u16;

// The status block and the result block's 16-bit registers.
std::vector<RegisterInfo> statusAndResultWords(const RegisterMapOptions& options,
                                               const std::string& convention) {
  using A = Access;
  return {
      u16("map_version", reg::kMapVersion, A::kRead, "",
          "Register map version (" + std::to_string(kRegisterMapVersion) +
              "); check it at PLC start. 3 added accept_override (9; accept ignores job)."),
      u16("heartbeat", reg::kHeartbeat, A::kRead, "",
          "Increments by 1 every heartbeat_period_ms while pickcelld is healthy; wraps "
          "65535 -> 0. Stalled = daemon dead or hung."),
      u16("state", reg::kState, A::kRead, "", "0 booting, 1 ready, 2 busy, 3 fault (fixed)."),
      u16("fault_code", reg::kFaultCode, A::kRead, "",
          "Why the cell is in fault (state 3), as a result code; 0 in every other state, "
          "also while booting."),
      u16("active_request_id", reg::kActiveRequestId, A::kRead, "",
          "request_id the cell took up last: it is working on it while state is busy, and "
          "has answered it otherwise."),
      u16("value_encoding", reg::kValueEncoding, A::kRead, "",
          "Encoding of 32-bit values: 0 float32, 1 scaled int32 (this cell: " +
              std::string(valueEncodingName(options.encoding)) + ")."),
      u16("word_order", reg::kWordOrder, A::kRead, "",
          "Word order of 32-bit values: 0 ABCD (high word first), 1 CDAB (this cell: " +
              std::string(wordOrderName(options.word_order)) + ")."),
      u16("pose_convention", reg::kPoseConvention, A::kRead, "",
          "Pose convention of robot_* and setpoint_*: 0 xyz_mm_rpy_deg, 1 xyz_m_rotvec_rad, "
          "3 xyz_m_thetau (this cell: " +
              convention + ")."),
      u16("heartbeat_period_ms", reg::kHeartbeatPeriodMs, A::kRead, "ms",
          "Heartbeat increment period (this cell: " + std::to_string(options.heartbeat_period_ms) +
              " ms)."),
      u16("response_id", reg::kResponseId, A::kRead, "",
          "Equals request_id once the result registers hold the complete result of that "
          "request; 0 (never a request) until the first answer."),
      u16("result_code", reg::kResultCode, A::kRead, "",
          "0 success (fixed); other codes see the result code table; 65535 pending."),
      u16("result_command", reg::kResultCommand, A::kRead, "",
          "The command this result answers (echo)."),
      u16("result_job", reg::kResultJob, A::kRead, "", "The job this result answers (echo)."),
  };
}

}  // namespace

std::vector<RegisterInfo> registerMap(const RegisterMapOptions& options) {
  validate(options);
  using A = Access;
  const std::string convention(conventionName(options.pose_convention));
  std::vector<RegisterInfo> map = statusAndResultWords(options, convention);
  const auto fields = poseFields(options.pose_convention);
  for (int i = 0; i < reg::kPoseValues; ++i) {
    map.push_back(real("setpoint_" + fields[i].name, reg::kSetpoint + 2 * i, A::kRead,
                       fields[i].unit,
                       "Flange target base_T_flange, " + fields[i].name + " (" + convention +
                           "); 0 unless result_code is 0 for locate_and_pick."));
  }
  map.push_back(u16("cycle_time_ms", reg::kCycleTimeMs, A::kRead, "ms",
                    "Time from accepting the request to publishing the result; saturates at "
                    "65535."));
  map.push_back(real("reprojection_rms_px", reg::kReprojectionRms, A::kRead, "px",
                     "RMS reprojection error of the target fit (capture_sample: of the captured "
                     "view); 0 if no target was fitted."));
  map.push_back(u16("command", reg::kCommand, A::kReadWrite, "",
                    "1 locate_and_pick (fixed); 2 to 9 commissioning, see the command code "
                    "table. Write before incrementing request_id."));
  map.push_back(u16("job", reg::kJob, A::kReadWrite, "",
                    "Selects the configured work target and grasp (locate_and_pick, "
                    "teach_grasp; other commands ignore it). Write before incrementing "
                    "request_id."));
  for (int i = 0; i < reg::kPoseValues; ++i) {
    map.push_back(real("robot_" + fields[i].name, reg::kRobotPose + 2 * i, A::kReadWrite,
                       fields[i].unit,
                       "Current flange pose base_T_flange, " + fields[i].name + " (" + convention +
                           "). Write before incrementing request_id."));
  }
  for (auto& info : internal::commissioningRegisters(options)) map.push_back(std::move(info));
  map.push_back(u16("request_id", reg::kRequestId, A::kReadWrite, "",
                    "Write a value other than 0 and different from the current one (current + 1; "
                    "65535 wraps to 1) to start a request: command, job and robot pose as they "
                    "are then are the request's. 0 starts nothing and cancels nothing."));
  std::sort(map.begin(), map.end(),
            [](const RegisterInfo& a, const RegisterInfo& b) { return a.address < b.address; });
  return map;
}

std::optional<RegisterFormat> parseRegisterFormat(std::string_view name) {
  if (name == "csv") return RegisterFormat::kCsv;
  if (name == "md" || name == "markdown") return RegisterFormat::kMarkdown;
  return std::nullopt;
}

void writeRegisterMap(std::ostream& out, RegisterFormat format, const RegisterMapOptions& options) {
  writeHeader(out, format, {"name", "address", "count", "type", "access", "unit", "description"});
  for (const auto& info : registerMap(options)) {
    writeRow(out, format,
             {info.name, std::to_string(info.address), std::to_string(info.count),
              typeName(info, options), info.access == Access::kRead ? "R" : "RW",
              unitText(info, options), info.description});
  }
}

void writeResultCodes(std::ostream& out, RegisterFormat format) {
  writeHeader(out, format, {"code", "name", "description"});
  for (auto code : allResultCodes()) {
    writeRow(out, format,
             {std::to_string(static_cast<std::uint16_t>(code)), std::string(resultCodeName(code)),
              std::string(resultCodeDescription(code))});
  }
}

}  // namespace pickcell::cell
