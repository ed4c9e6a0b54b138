// The files commissioning keeps under the state directory (the unit's StateDirectory,
// /var/lib/pickcell by default):
//   calibration.yaml           the active calibration (accept), an ordinary calibration file
//   calibration.previous.yaml  the one it replaced (rollback swaps the two)
//   grasps.yaml                taught work_T_flange per job (teach_grasp)
//   capture/                   the current capture set (capture_set.hpp); capture-<time>/ old ones
// When the configuration's own calibration was in service at an accept, its bytes are kept as
// calibration.previous.yaml behind a first comment line naming the configuration's file (a "kept
// copy"), so that rollback returns to it. While a kept copy is calibration.yaml (after such a
// rollback), the configuration's file is the one in service, also after a restart.
// Every file is replaced atomically (io::writeFileAtomically), so a crash at any moment leaves
// either the old or the new state, and the daemon starts from whichever it finds.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>

#include "calibration/calibration_file.hpp"
#include "cell/pick_cycle.hpp"
#include "geometry/transform.hpp"

namespace pickcell::cell {

class StateStore {
 public:
  explicit StateStore(std::filesystem::path directory) : directory_(std::move(directory)) {}

  const std::filesystem::path& directory() const { return directory_; }
  std::filesystem::path activeFile() const { return directory_ / "calibration.yaml"; }
  std::filesystem::path previousFile() const { return directory_ / "calibration.previous.yaml"; }
  std::filesystem::path graspsFile() const { return directory_ / "grasps.yaml"; }
  std::filesystem::path captureDirectory() const { return directory_ / "capture"; }

  /// The accepted calibration, nullopt when none was accepted or the active file is a kept copy
  /// (the configuration's file is in service). Throws pickcell::InputError for a file that
  /// exists but cannot be read or is not an eye-to-hand calibration.
  std::optional<calibration::CalibrationRecord> readActive() const;
  bool hasPrevious() const;
  /// The configuration file that `file` is a kept copy of; nullopt for an ordinary calibration
  /// file and for one that does not exist.
  static std::optional<std::filesystem::path> keptConfiguration(const std::filesystem::path& file);

  /// Makes `record` the active calibration; what was in service becomes the previous one: the
  /// active file, or without one a kept copy of `configuration_file` (the configuration's
  /// calibration, when it is in service). With neither nothing was in service and an old
  /// previous file is removed. Returns why `configuration_file` could not be kept ("" when it
  /// was or none was given); there is then no previous. Throws pickcell::InputError when a file
  /// cannot be written; the active one is then unchanged.
  std::string accept(const calibration::CalibrationRecord& record,
                     const std::optional<std::filesystem::path>& configuration_file = {});
  /// Swaps the active and the previous calibration and returns the new active one. Throws
  /// pickcell::InputError without a previous calibration or when a file cannot be written.
  calibration::CalibrationRecord rollback();

  /// Taught grasps by job id (empty without the file). Throws pickcell::InputError naming the key.
  std::map<std::uint16_t, geometry::Transform> readGrasps() const;
  /// Replaces grasps.yaml. Throws pickcell::InputError; the old file is then unchanged.
  void writeGrasps(const std::map<std::uint16_t, geometry::Transform>& grasps) const;

 private:
  std::filesystem::path directory_;
};

/// What the cell needs from an eye-to-hand calibration record; `file` names it in messages.
/// Throws pickcell::InputError (key `mount`) for an eye-in-hand record.
CellCalibration cellCalibration(const calibration::CalibrationRecord& record,
                                const std::string& file);

}  // namespace pickcell::cell
