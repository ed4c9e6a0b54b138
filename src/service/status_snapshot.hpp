// What the status page, /status.json and /metrics show: one plain StatusSnapshot, copied out of
// the running service, and CycleStats, the counters and cycle times the cycle thread feeds.
//
// The cycle thread calls CycleStats::record() once per answered request (a few hundred ns under
// a mutex); the HTTP threads call snapshot(), which copies under the same mutex and sorts
// outside it, so a page load never holds up a cycle. The text forms (statusJson,
// prometheusText) are pure functions of a snapshot.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cell/register_map.hpp"

namespace pickcell::service {

/// Upper bounds (seconds) of pickcell_cycle_seconds' buckets; "+Inf" follows them. A pick cycle
/// takes tens of milliseconds, a grab timeout seconds.
inline constexpr std::array<double, 12> kCycleBucketsSeconds = {
    0.01, 0.025, 0.05, 0.075, 0.1, 0.15, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0};

/// Cycles the percentiles look back over.
inline constexpr std::size_t kCycleWindow = 1000;

/// Cycle times since start, in the buckets above (each bucket counts its own range only; the
/// Prometheus text makes them cumulative).
struct CycleHistogram {
  std::array<std::uint64_t, kCycleBucketsSeconds.size() + 1> buckets{};  ///< last: above 10 s
  std::uint64_t count = 0;
  double sum_seconds = 0;
};

/// The calibration in service.
struct CalibrationStatus {
  bool active = false;
  std::string created;  ///< when it was computed (UTC, ISO 8601); empty when not known
  std::string verdict;  ///< calibration::verdictName; empty when not known
  double sigma_mm = 0;  ///< largest per-axis 1 sigma of base_T_camera; 0 when not known
  double sigma_deg = 0;
  std::string file;  ///< where it was read from
};

struct StatusSnapshot {
  cell::CellState state = cell::CellState::kBooting;
  /// The fault_code register: why the cell is in fault (or booting); kSuccess for none.
  cell::ResultCode fault = cell::ResultCode::kSuccess;
  std::string fault_reason;  ///< the status line's reason while in fault
  CalibrationStatus calibration;
  /// Answered requests per result name (resultCodeName) since start.
  std::map<std::string, std::uint64_t> counts;
  /// Nearest-rank percentiles of the last kCycleWindow timed cycles (ms); nullopt before one.
  std::optional<double> p50_ms;
  std::optional<double> p99_ms;
  std::size_t window_cycles = 0;  ///< timed cycles the percentiles are over
  CycleHistogram cycle_seconds;
  int modbus_clients = 0;
  std::uint16_t heartbeat = 0;
  std::uint64_t records_dropped = 0;
  /// Names (without ".png") of files in the records directory, served as /records/NAME.png:
  /// the last image and its overlay, and the last failures' overlays (newest first). Empty:
  /// none.
  std::string last_image;
  std::string last_overlay;
  std::vector<std::string> last_failures;
  std::string version;  ///< pickcelld's version
};

/// The cycle thread's counters. Thread-safe; record() and snapshot() take one short lock.
class CycleStats {
 public:
  /// One answered request with result `result_name`; `cycle_ms` when its time should count
  /// (picks; not busy answers or commands answered at once). Never blocks on I/O.
  void record(std::string_view result_name, std::optional<double> cycle_ms);
  /// Fills counts, p50_ms, p99_ms, window_cycles and cycle_seconds of `out`.
  void fill(StatusSnapshot& out) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::uint64_t, std::less<>> counts_;
  std::array<double, kCycleWindow> ring_{};
  std::size_t ring_size_ = 0;
  std::size_t ring_next_ = 0;
  CycleHistogram histogram_;
};

/// Nearest-rank percentile (0 < p <= 100) of `values` (reordered); nullopt when empty.
std::optional<double> percentile(std::vector<double>& values, double p);

/// /status.json: {version, state, fault, fault_reason, calibration {active, created, verdict,
/// sigma_mm, sigma_deg, file}, counts {name: n}, cycles, cycle_ms {p50, p99}, modbus_clients,
/// heartbeat, records_dropped, last_image, last_overlay, last_failures}. Unknown values are
/// null. Ends with a newline.
std::string statusJson(const StatusSnapshot& status);

/// /metrics in the Prometheus text format 0.0.4 (kPrometheusContentType): HELP and TYPE lines,
/// pickcell_cycles_total{result}, pickcell_cycle_seconds (histogram), pickcell_state,
/// pickcell_fault_code, pickcell_modbus_clients, pickcell_records_dropped_total,
/// pickcell_heartbeat.
std::string prometheusText(const StatusSnapshot& status);

inline constexpr const char* kPrometheusContentType = "text/plain; version=0.0.4; charset=utf-8";

/// A label value in double quotes with the format's escapes (\\, \", \n).
std::string prometheusLabelValue(std::string_view value);

/// A sample value: integers as integers, others in shortest round-trip form, +Inf, -Inf, NaN.
std::string prometheusNumber(double value);

}  // namespace pickcell::service
