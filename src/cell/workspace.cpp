#include "cell/workspace.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "io/errors.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::cell {
namespace {

using io::yaml_read::numberText;

std::string vec3Text(const Eigen::Vector3d& v) {
  char text[96];
  std::snprintf(text, sizeof text, "(%.1f, %.1f, %.1f)", v.x(), v.y(), v.z());
  return text;
}

std::string fixed(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

}  // namespace

std::optional<WorkspaceProblem> workspaceProblem(const Workspace& workspace) {
  if (!workspace.min_mm.allFinite()) return WorkspaceProblem{"min", "expected 3 finite numbers"};
  if (!workspace.max_mm.allFinite()) return WorkspaceProblem{"max", "expected 3 finite numbers"};
  for (int i = 0; i < 3; ++i) {
    if (!(workspace.min_mm[i] < workspace.max_mm[i])) {
      return WorkspaceProblem{"max", "must be greater than 'min' on every axis (axis " +
                                         std::string(1, "xyz"[i]) + ": min " +
                                         numberText(workspace.min_mm[i]) + ", max " +
                                         numberText(workspace.max_mm[i]) + ")"};
    }
  }
  if (!(workspace.max_tilt_deg > 0 && workspace.max_tilt_deg <= 180)) {
    return WorkspaceProblem{
        "max_tilt_deg", "is " + numberText(workspace.max_tilt_deg) + ", expected 0 < deg <= 180"};
  }
  if (!workspace.tool_down.allFinite()) {
    return WorkspaceProblem{"tool_down",
                            "has a value that is not finite, expected 3 finite numbers"};
  }
  if (!(workspace.tool_down.norm() >= 1e-9)) {
    return WorkspaceProblem{"tool_down", "is the zero vector, expected a direction"};
  }
  return std::nullopt;
}

void validate(const Workspace& workspace, const std::string& file) {
  if (const auto problem = workspaceProblem(workspace)) {
    throw InputError(file, 0, problem->key(), problem->reason);
  }
}

std::optional<SetpointProblem> checkSetpoint(const Workspace& workspace,
                                             const geometry::Transform& base_T_flange) {
  const Eigen::Vector3d origin = base_T_flange.translation();
  if ((origin.array() < workspace.min_mm.array()).any() ||
      (origin.array() > workspace.max_mm.array()).any()) {
    return SetpointProblem{ResultCode::kOutsideWorkspace,
                           "flange origin " + vec3Text(origin) + " mm is outside the box " +
                               vec3Text(workspace.min_mm) + " .. " + vec3Text(workspace.max_mm)};
  }
  const Eigen::Vector3d flange_z = base_T_flange.linear().col(2);
  const double cos_tilt = std::clamp(flange_z.dot(workspace.tool_down.normalized()), -1.0, 1.0);
  const double tilt_deg = geometry::radToDeg(std::acos(cos_tilt));
  if (tilt_deg > workspace.max_tilt_deg) {
    return SetpointProblem{ResultCode::kTiltLimit, "flange z axis is " + fixed(tilt_deg, 1) +
                                                       " deg from tool_down, limit " +
                                                       fixed(workspace.max_tilt_deg, 1) + " deg"};
  }
  return std::nullopt;
}

}  // namespace pickcell::cell
