// What feeds the status page in pickcelld: the cycle thread reports each answered request and
// each resting-state change here, and the status server's threads take snapshots. The daemon
// (cell_service) only forwards its hooks; everything the page shows is gathered in this one
// place, with short locks, so a page load never holds up a cycle.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cell/pick_cycle.hpp"
#include "cell/register_bank.hpp"
#include "service/http_status.hpp"
#include "service/logging.hpp"
#include "service/status_snapshot.hpp"

namespace pickcell::service {

/// What the cycle records add to the page (service/cycle_records.*).
struct RecordsStatus {
  std::uint64_t dropped = 0;
  std::string last_image;                  ///< file name without ".png"; empty: none
  std::string last_overlay;                ///< file name without ".png"
  std::vector<std::string> last_failures;  ///< overlays' names without ".png", newest first
};

class StatusFeed {
 public:
  /// `bank` (registers: state, fault code, heartbeat) must outlive the feed; `modbus_clients`
  /// answers the connections now (thread-safe; may be empty: 0).
  StatusFeed(const cell::RegisterBank& bank, std::function<int()> modbus_clients);

  // ---- the cycle thread ----
  /// The controller's status hook: remembers the fault's reason ("fault: CODE: reason").
  void onStatus(cell::CellState state, const std::string& text);
  /// The controller's cycle_done hook: counts the result; picks (locate_and_pick, not busy)
  /// are timed. A successful accept or rollback takes `in_service` as the calibration now in
  /// service, with `verdict_register` (accept: the accepted solve's verdict) as its verdict.
  void onCycleDone(const cell::CycleOutcome& outcome,
                   const std::optional<cell::CellCalibration>& in_service,
                   std::uint16_t verdict_register);
  /// The calibration in service (at start, after a reload); `verdict` empty when not known.
  void setCalibration(const std::optional<cell::CellCalibration>& calibration,
                      const std::string& verdict);
  /// After a configuration reload: the calibration in service now. The verdict known so far
  /// stays when it is the same calibration (same file and sigmas), else it is not known.
  void reloadCalibration(const std::optional<cell::CellCalibration>& calibration);
  /// Where records_dropped and the record images come from; may be empty.
  void setRecordsSource(std::function<RecordsStatus()> source);
  void setVersion(const std::string& version);

  // ---- any thread ----
  StatusSnapshot snapshot() const;

 private:
  const cell::RegisterBank& bank_;
  std::function<int()> modbus_clients_;
  CycleStats cycle_stats_;
  mutable std::mutex mutex_;  // everything below
  CalibrationStatus calibration_;
  std::string fault_reason_;
  std::function<RecordsStatus()> records_;
  std::string version_;
};

/// The verdict register's value as a calibration::verdictName; "" for none (0xFFFF).
std::string verdictText(std::uint16_t verdict_register);

/// The `http:` settings as the daemon reads them.
struct StatusServerSettings {
  std::string bind = "127.0.0.1";
  std::uint16_t port = 8080;  ///< 0: no server
  std::vector<std::string> allowed_clients;
  std::filesystem::path state_directory;  ///< records/ and calibration-report/ are under it
};

/// The status server for `settings`, serving `feed`, not started; nullptr when port is 0 or
/// the port cannot be had: the page is no part of picking, so that is logged as an error and
/// the cell runs on without it.
std::unique_ptr<HttpStatusServer> openStatusServer(const StatusServerSettings& settings,
                                                   const StatusFeed& feed, Logger& log);

}  // namespace pickcell::service
