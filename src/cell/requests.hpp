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
  /// The flange target; written to setpoint_* only when code is kSuccess (else they read 0).
  geometry::Transform base_T_flange = geometry::Transform::Identity();
  std::uint32_t cycle_time_ms = 0;  ///< saturates at 65535 in the register
  double reprojection_rms_px = 0;
};

}  // namespace pickcell::cell
