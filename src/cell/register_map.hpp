// The Modbus register map between the PLC and pickcelld: addresses, codes and the printable table.
//
// All registers are holding registers (FC03 read, FC06/FC16 write), 0-based protocol addresses
// (add 40001 for the classic 4xxxx notation). The map has four blocks at fixed bases so that
// later versions can append registers to a block without moving anything:
//   status        at   0 (read-only)   heartbeat, state, fault detail, the active encoding
//   result        at 100 (read-only)   published atomically: response_id, result_code, setpoint
//   request       at 200 (read-write)  command, job, robot pose, request_id
//   commissioning at 300 (read-only)   capture count, solve state and result, checks, next pose
// Addresses between blocks are unmapped: reading or writing them gives exception 02.
//
// The numbers marked "fixed" are relied on by outside tools and never change meaning.
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "cell/word_codec.hpp"
#include "geometry/pose_convention.hpp"

namespace pickcell::io::yaml_read {
class MapReader;
}

namespace pickcell::cell {

/// Bumped whenever an address or a meaning changes; appending registers to a block also bumps it.
/// Version 2 added the commissioning block, the commands 2 to 8 and the result codes 14 to 19.
/// Version 3: command 9 accept_override is the only way to accept a verdict that is not ok
/// (accept no longer reads `job`, so a job left from a pick cannot override); rollback after the
/// first accept returns to the configuration's calibration (calibration_source 1); check_error_*
/// read kNoCheckValue and drift_warning 0 after a check_pose that failed; calib_* read none
/// while a solve runs. fault_code is 0 while booting, as in version 2 (only its text changed).
inline constexpr std::uint16_t kRegisterMapVersion = 3;

/// check_error_mm / _deg when there is no check to show: none since start, or the last
/// check_pose failed. Negative, so that no distance or angle can be mistaken for it.
inline constexpr double kNoCheckValue = -1.0;

namespace reg {
// Status block (read-only).
inline constexpr std::uint16_t kStatusBase = 0;
inline constexpr std::uint16_t kMapVersion = 0;
inline constexpr std::uint16_t kHeartbeat = 1;
inline constexpr std::uint16_t kState = 2;
inline constexpr std::uint16_t kFaultCode = 3;
inline constexpr std::uint16_t kActiveRequestId = 4;
inline constexpr std::uint16_t kValueEncoding = 5;
inline constexpr std::uint16_t kWordOrder = 6;
inline constexpr std::uint16_t kPoseConvention = 7;
inline constexpr std::uint16_t kHeartbeatPeriodMs = 8;
inline constexpr std::uint16_t kStatusEnd = 9;  // one past the last status register

// Result block (read-only, one atomic snapshot).
inline constexpr std::uint16_t kResultBase = 100;
inline constexpr std::uint16_t kResponseId = 100;
inline constexpr std::uint16_t kResultCode = 101;
inline constexpr std::uint16_t kResultCommand = 102;
inline constexpr std::uint16_t kResultJob = 103;
inline constexpr std::uint16_t kSetpoint = 104;  // 6 values x 2 registers: 104..115
inline constexpr std::uint16_t kCycleTimeMs = 116;
inline constexpr std::uint16_t kReprojectionRms = 117;  // 2 registers: 117..118
inline constexpr std::uint16_t kResultEnd = 119;

// Request block (written by the PLC).
inline constexpr std::uint16_t kRequestBase = 200;
inline constexpr std::uint16_t kCommand = 200;
inline constexpr std::uint16_t kJob = 201;
inline constexpr std::uint16_t kRobotPose = 202;  // 6 values x 2 registers: 202..213
inline constexpr std::uint16_t kRequestId = 214;
inline constexpr std::uint16_t kRequestEnd = 215;

// Commissioning block (read-only). Unlike the result block it is not cleared by a new request:
// each value holds until a command or the background solve changes it, always in one
// transaction, and before the result of the command that changed it is published.
inline constexpr std::uint16_t kCommissionBase = 300;
inline constexpr std::uint16_t kSampleCount = 300;
inline constexpr std::uint16_t kSolveState = 301;
inline constexpr std::uint16_t kSolveCount = 302;
inline constexpr std::uint16_t kCalibVerdict = 303;
inline constexpr std::uint16_t kCalibOutliers = 304;
inline constexpr std::uint16_t kCalibSamplesUsed = 305;
inline constexpr std::uint16_t kCalibRms = 306;             // 2 registers
inline constexpr std::uint16_t kCalibSigmaMm = 308;         // 2 registers
inline constexpr std::uint16_t kCalibSigmaDeg = 310;        // 2 registers
inline constexpr std::uint16_t kCalibPredictedError = 312;  // 2 registers
inline constexpr std::uint16_t kCalibrationSource = 314;
inline constexpr std::uint16_t kDriftWarning = 315;
inline constexpr std::uint16_t kCheckErrorMm = 316;   // 2 registers
inline constexpr std::uint16_t kCheckErrorDeg = 318;  // 2 registers
inline constexpr std::uint16_t kNextPoseIndex = 320;
inline constexpr std::uint16_t kNextPose = 321;  // 6 values x 2 registers: 321..332
inline constexpr std::uint16_t kCommissionEnd = 333;

/// Size of a flat image of the whole address range (0 .. kCommissionEnd - 1).
inline constexpr std::uint16_t kAddressSpan = kCommissionEnd;
inline constexpr int kPoseValues = 6;
}  // namespace reg

/// `state` register. Fixed.
enum class CellState : std::uint16_t {
  kBooting = 0,
  kReady = 1,
  kBusy = 2,
  kFault = 3,
};

/// `command` register (the command code table: commandName, commandDescription).
enum class Command : std::uint16_t {
  kNone = 0,           ///< no operation; a request with it is answered kUnknownCommand
  kLocateAndPick = 1,  ///< fixed: locate the work target, answer the flange setpoint
  kCaptureSample = 2,  ///< grab, detect the flange board, add (image, robot_*) to the capture set
  kSolve = 3,          ///< start calibrating the capture set in the background
  kAccept = 4,         ///< make the last solved calibration active; only with an ok verdict
  kRollback = 5,       ///< make the calibration active before the last accept active again
  kCheckPose = 6,      ///< compare robot_* with the flange pose the camera sees
  kTeachGrasp = 7,     ///< learn the job's work_T_flange from the image and robot_*
  kClearSamples = 8,   ///< start a new capture set (the old one is kept, renamed)
  kAcceptOverride = 9,  ///< accept even though calib_verdict is not ok
};

/// `solve_state` register.
enum class SolveState : std::uint16_t {
  kNone = 0,     ///< no solve since the daemon started
  kRunning = 1,  ///< a solve is running; calibration commands answer busy
  kDone = 2,     ///< the last solve ended; calib_* hold its result
};

/// `calibration_source` register: where the active calibration came from.
enum class CalibrationSource : std::uint16_t {
  kNone = 0,           ///< no calibration: picks answer calibration_missing
  kConfiguration = 1,  ///< the configuration's `calibration` file (also rolled back to)
  kStateDirectory = 2,  ///< accepted (or rolled back) through commissioning
};

/// `result_code` register (and `fault_code`, which uses the same numbers). 0 is fixed.
enum class ResultCode : std::uint16_t {
  kSuccess = 0,             ///< fixed; setpoint registers hold the target
  kBusy = 1,                ///< request arrived while another was running; rejected, retry
  kUnknownCommand = 2,      ///< `command` is not a known command
  kUnknownJob = 3,          ///< `job` selects no configured work target / grasp
  kTargetNotFound = 4,      ///< the target was not detected in the image
  kCalibrationMissing = 5,  ///< no valid calibration, or it belongs to another camera
  kCameraFault = 6,         ///< grab failed, timeout, camera disconnected
  kOutsideWorkspace = 7,    ///< setpoint outside the configured workspace box
  kTiltLimit = 8,           ///< setpoint tilts the tool beyond the configured limit
  kInvalidRobotPose = 9,    ///< robot_* registers do not form a valid pose (NaN, bad rotation)
  kPoorDetection = 10,      ///< target found but the fit residual exceeds the limit
  kNotReady = 11,           ///< request while booting or in fault
  kTimeout = 12,            ///< the cycle exceeded its time budget
  kInternalError = 13,      ///< bug or unexpected failure; see the daemon log
  kNothingToAccept = 14,    ///< accept with no solution to take, rollback with nothing before
  kVerdictNotOk = 15,       ///< accept refused: the verdict is not ok (accept_override takes it)
  kDuplicatePose = 16,      ///< capture with a robot pose already in the capture set
  kTooFewSamples = 17,      ///< solve with fewer samples than commissioning.min_samples
  kStorageError = 18,       ///< the state directory could not be written; nothing changed
  kNotConfigured = 19,      ///< the command needs the configuration's `commissioning` section
  kPending = 0xFFFF,        ///< no valid result: a request is in progress, or none was made yet
};

std::string_view cellStateName(CellState state);
std::string_view commandName(Command command);
std::string_view commandDescription(Command command);
/// Every command except kNone, in numeric order.
std::vector<Command> allCommands();
/// The command a `command` register value names; nullopt for kNone and unknown values.
std::optional<Command> knownCommand(std::uint16_t code);
std::string_view resultCodeName(ResultCode code);
std::string_view resultCodeDescription(ResultCode code);
/// Every defined result code, in numeric order (kPending last).
std::vector<ResultCode> allResultCodes();

/// Value of the `pose_convention` status register for a convention.
std::uint16_t poseConventionCode(geometry::PoseConvention convention);

/// What the map looks like on a given cell (it is printed with these choices).
struct RegisterMapOptions {
  ValueEncoding encoding = ValueEncoding::kFloat32;
  WordOrder word_order = WordOrder::kAbcd;
  /// Convention of robot_* and setpoint_*; must have 6 values (xyz_mm_rpy_deg, xyz_m_rotvec_rad,
  /// xyz_m_thetau).
  geometry::PoseConvention pose_convention = geometry::PoseConvention::kXyzMmRpyDeg;
  /// Period at which the daemon increments `heartbeat`; shown in `heartbeat_period_ms`.
  std::uint16_t heartbeat_period_ms = 100;
};

/// Throws pickcell::InputError (key `modbus.pose_convention` / `modbus.heartbeat_period_ms`) for
/// a convention that is not 6 values or a zero heartbeat period.
void validate(const RegisterMapOptions& options);

/// Reads the register-map keys of a `modbus:` mapping (float_word_order, value_encoding,
/// pose_convention, heartbeat_period_ms; other keys are left to the caller). Throws
/// pickcell::InputError naming the key.
RegisterMapOptions parseRegisterMapOptions(const io::yaml_read::MapReader& modbus);

enum class Access : std::uint8_t { kRead, kReadWrite };
enum class RegisterType : std::uint8_t {
  kUint16,  ///< one register
  kReal32,  ///< two registers, float32 or scaled int32 in the configured word order
};

struct RegisterInfo {
  std::string name;
  std::uint16_t address = 0;
  std::uint16_t count = 1;
  RegisterType type = RegisterType::kUint16;
  Access access = Access::kRead;
  std::string unit;        ///< "" when dimensionless
  double scaled_step = 0;  ///< one int32 count in `unit` (scaled_int32 only; 0 for uint16)
  std::string description;
};

/// Step of one scaled_int32 count: 0.001 for mm, deg and px; 1e-6 for m and rad (so lengths are
/// always 1 um per count).
double scaledStep(std::string_view unit);

/// The pose value names and units of a 6-value convention, e.g. x..yaw in mm/deg.
struct PoseField {
  std::string name;
  std::string unit;
};
std::vector<PoseField> poseFields(geometry::PoseConvention convention);

/// The whole map, sorted by address. Names of pose registers follow the convention
/// (setpoint_roll for xyz_mm_rpy_deg, setpoint_rx for xyz_m_rotvec_rad ...).
std::vector<RegisterInfo> registerMap(const RegisterMapOptions& options);

enum class RegisterFormat : std::uint8_t { kCsv, kMarkdown };
std::optional<RegisterFormat> parseRegisterFormat(std::string_view name);  // "csv" | "md"

/// Prints the map as a table: name, address, count, type, access, unit, description.
void writeRegisterMap(std::ostream& out, RegisterFormat format, const RegisterMapOptions& options);
/// Prints the result codes as a table: code, name, description.
void writeResultCodes(std::ostream& out, RegisterFormat format);
/// Prints the command codes as a table: code, name, description.
void writeCommandCodes(std::ostream& out, RegisterFormat format);
/// Prints the calib_verdict codes as a table: code, name, what to do.
void writeVerdictCodes(std::ostream& out, RegisterFormat format);

namespace internal {
/// The commissioning block's entries (register_map_commissioning.cpp).
std::vector<RegisterInfo> commissioningRegisters(const RegisterMapOptions& options);
RegisterInfo u16(std::string name, std::uint16_t address, Access access, std::string unit,
                 std::string description);
RegisterInfo real(std::string name, std::uint16_t address, Access access, std::string unit,
                  std::string description);
void writeRow(std::ostream& out, RegisterFormat format, const std::vector<std::string>& fields);
void writeHeader(std::ostream& out, RegisterFormat format, const std::vector<std::string>& names);
}  // namespace internal

}  // namespace pickcell::cell
