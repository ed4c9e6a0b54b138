// `pickcell replay`: the recorded images of the cycle records ring run again through a pick
// cycle built from the configuration as it is now (calibration, jobs, workspace, limits), each
// image once and in the order of the records, with the job its request named. Shows whether a
// new calibration or configuration would have answered the same: result and setpoint per record.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cell/pick_cycle.hpp"
#include "geometry/transform.hpp"
#include "service/record_files.hpp"

namespace pickcell::service {

struct ReplayRow {
  std::uint64_t id = 0;  ///< the record's
  std::uint16_t request_id = 0;
  std::uint16_t job = 0;
  std::string recorded_result;  ///< result name as recorded
  double recorded_rms_px = 0;   ///< 0 when the record has none
  /// The setpoint the record answered (a successful pick), in the base frame.
  std::optional<geometry::Transform> recorded_base_T_flange;
  /// Why the record was not run again ("no image kept", "not a pick: accept"); empty if it was.
  std::string skipped;
  /// The replayed cycle (when not skipped).
  std::optional<cell::CycleOutcome> replayed;
  /// Both successful: how far the new setpoint is from the recorded one.
  std::optional<double> moved_mm;
  std::optional<double> moved_deg;
};

struct ReplaySummary {
  std::size_t records = 0;
  std::size_t replayed = 0;
  std::size_t same_result = 0;
  std::size_t changed_result = 0;
  double max_moved_mm = 0;
  double max_moved_deg = 0;
};

/// Replays `records` (from readRecordFiles(dir)) through PickCycle(config). The records'
/// setpoints are read in their own `pose_convention`. Never throws for a bad record: it is
/// skipped with the reason. Throws pickcell::InputError when `config` is not valid.
std::vector<ReplayRow> replayRecords(const std::vector<RecordFile>& records,
                                     const std::filesystem::path& dir,
                                     cell::PickCycleConfig config);

ReplaySummary summarize(const std::vector<ReplayRow>& rows);

}  // namespace pickcell::service
