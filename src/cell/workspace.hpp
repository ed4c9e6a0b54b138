// The limits a flange setpoint must satisfy before it goes to the PLC, their one validator and
// the check of a setpoint against them.
//
// The validator's errors name the daemon's YAML keys (pickcelld.yaml, `workspace:` block):
// workspace.min, workspace.max, workspace.max_tilt_deg, workspace.tool_down.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "cell/register_map.hpp"
#include "geometry/transform.hpp"

namespace pickcell::cell {

/// Limits a setpoint must satisfy before it is handed to the PLC.
struct Workspace {
  Eigen::Vector3d min_mm{-2000, -2000, -2000};  ///< box for the flange origin, base frame
  Eigen::Vector3d max_mm{2000, 2000, 2000};
  /// Largest angle between the flange z axis and `tool_down` (base frame), degrees.
  double max_tilt_deg = 60;
  /// Any non-zero length; checkSetpoint() uses its direction.
  Eigen::Vector3d tool_down{0, 0, -1};
};

/// Why a workspace is unusable: `field` is the key inside the `workspace:` block ("min", "max",
/// "max_tilt_deg" or "tool_down"), key() the full YAML key.
struct WorkspaceProblem {
  std::string field;
  std::string reason;
  std::string key() const { return "workspace." + field; }
};

/// The rules: min and max finite, min < max on every axis, 0 < max_tilt_deg <= 180, tool_down
/// finite and non-zero. Returns the first broken one (in that order), or nullopt.
std::optional<WorkspaceProblem> workspaceProblem(const Workspace& workspace);

/// Throws pickcell::InputError(file, 0, problem.key(), problem.reason) for the first broken rule.
void validate(const Workspace& workspace, const std::string& file = {});

/// Why a setpoint may not go to the robot.
struct SetpointProblem {
  ResultCode code = ResultCode::kOutsideWorkspace;  ///< kOutsideWorkspace or kTiltLimit
  std::string detail;
};

/// The flange origin inside the box (bounds included), then the flange z axis within
/// max_tilt_deg of tool_down. nullopt when the setpoint may be sent.
std::optional<SetpointProblem> checkSetpoint(const Workspace& workspace,
                                             const geometry::Transform& base_T_flange);

}  // namespace pickcell::cell
