// The plain values that pass between the register bank, the pick cycle and the controller: one
// request as the PLC wrote it and one complete answer to it. No locks, no threads here; the
// register bank (register_bank.hpp) builds them from and writes them to the registers.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "cell/register_map.hpp"
#include "geometry/transform.hpp"

namespace pickcell::cell {

/// What the PLC asked for, as one consistent snapshot of the request block.
struct PlcRequest {
  /// Counts changes of request_id written by the PLC since start; 0 = no request yet. Unlike
  /// request_id it never repeats, so a PLC that writes 5, 6, 5 is still seen as two new requests.
  std::uint64_t generation = 0;
  std::uint16_t request_id = 0;
  std::uint16_t command = 0;  ///< raw register value; compare with Command
  std::uint16_t job = 0;
  /// robot_* decoded into the configured convention's units.
  std::array<double, reg::kPoseValues> robot_values{};
  /// The robot flange pose, or nullopt when robot_values are no valid pose in the convention.
  std::optional<geometry::Transform> base_T_flange;
};

/// A complete answer to one request.
struct CycleResult {
  std::uint16_t response_id = 0;  ///< the request_id this answers
  /// PlcRequest::generation this answers; 0 checks response_id alone.
  std::uint64_t generation = 0;
  ResultCode code = ResultCode::kInternalError;
  std::uint16_t command = 0;
  std::uint16_t job = 0;
  /// The flange target; written to setpoint_* only when code is kSuccess and carries_setpoint
  /// (else they read 0).
  geometry::Transform base_T_flange = geometry::Transform::Identity();
  /// False for answers that are no flange target (the commissioning commands): their setpoint
  /// registers read 0 even on success, so nothing but a pick can hand the robot a target.
  bool carries_setpoint = true;
  std::uint32_t cycle_time_ms = 0;  ///< saturates at 65535 in the register
  double reprojection_rms_px = 0;
};

/// The commissioning block's values (register_map.hpp, 300..332), published as a whole.
struct CommissioningRegisters {
  std::uint16_t sample_count = 0;
  SolveState solve_state = SolveState::kNone;
  std::uint16_t solve_count = 0;
  std::uint16_t verdict = 0xFFFF;  ///< calibration::Verdict, 0xFFFF none yet
  std::uint16_t outliers = 0;
  std::uint16_t samples_used = 0;
  double rms_px = 0;
  double sigma_mm = 0;
  double sigma_deg = 0;
  double predicted_error_mm = 0;
  CalibrationSource source = CalibrationSource::kNone;
  bool drift_warning = false;
  double check_error_mm = 0;
  double check_error_deg = 0;
  std::optional<std::uint16_t> next_pose_index;  ///< nullopt: no suggestion (reads 65535)
  geometry::Transform next_pose = geometry::Transform::Identity();  ///< base_T_flange, mm
};

}  // namespace pickcell::cell
