// The `commissioning:` and `state_directory` keys of pickcelld.yaml (README, "Commissioning a
// cell"), and what the state directory overrides at start: an accepted calibration takes
// precedence over the `calibration` key, taught grasps over jobs[].work_T_flange.
#pragma once

#include <filesystem>
#include <optional>

#include "cell/commissioning.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::service {

struct DaemonConfig;

/// Parses `commissioning:` (relative files against `base_dir`). The lens must be of
/// `image_width` x `image_height` when those are known (> 0). Throws pickcell::InputError
/// naming the key (`commissioning.camera`, `commissioning.plan.reach.min`, ...).
cell::CommissioningConfig parseCommissioning(const io::yaml_read::MapReader& map,
                                             const std::filesystem::path& base_dir,
                                             int image_width, int image_height,
                                             const cell::Workspace& workspace);

/// Applies the state directory: its calibration.yaml (if any) replaces config.calibration, its
/// grasps.yaml replaces the named jobs' work_T_flange (taught_jobs; grasps of jobs the
/// configuration does not have go to stale_grasps). Throws pickcell::InputError naming the state
/// file when one cannot be read.
void applyStateDirectory(DaemonConfig& config);

}  // namespace pickcell::service
