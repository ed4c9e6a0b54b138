#include "service/status_snapshot.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "io/json_write.hpp"

namespace pickcell::service {
namespace {

io::Document textOrNull(const std::string& text) {
  return text.empty() ? io::Document(nullptr) : io::Document(text);
}

io::Document numberOrNull(const std::optional<double>& value) {
  return value ? io::Document(*value) : io::Document(nullptr);
}

io::Document calibrationJson(const CalibrationStatus& c) {
  io::Document d = io::Document::object();
  d["active"] = c.active;
  d["created"] = textOrNull(c.created);
  d["verdict"] = textOrNull(c.verdict);
  // 0 means "not known" (a calibration without a covariance), never "perfect".
  d["sigma_mm"] = c.active && c.sigma_mm > 0 ? io::Document(c.sigma_mm) : io::Document(nullptr);
  d["sigma_deg"] = c.active && c.sigma_deg > 0 ? io::Document(c.sigma_deg) : io::Document(nullptr);
  d["file"] = textOrNull(c.file);
  return d;
}

// HELP text escapes: backslash and line feed only (the format's rule for docstrings).
std::string helpText(std::string_view text) {
  std::string out;
  for (const char c : text) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

void header(std::string& out, std::string_view name, std::string_view type, std::string_view help) {
  out += "# HELP " + std::string(name) + " " + helpText(help) + "\n";
  out += "# TYPE " + std::string(name) + " " + std::string(type) + "\n";
}

void sample(std::string& out, std::string_view name, std::string_view labels, double value) {
  out += std::string(name) + (labels.empty() ? "" : "{" + std::string(labels) + "}") + " " +
         prometheusNumber(value) + "\n";
}

// Every final result code appears (0 until seen), so rate() has a series from the start; names
// recorded that are not in the table keep their own series.
std::map<std::string, std::uint64_t> countsWithEveryCode(const StatusSnapshot& status) {
  std::map<std::string, std::uint64_t> counts = status.counts;
  for (const cell::ResultCode code : cell::allResultCodes()) {
    if (code == cell::ResultCode::kPending) continue;  // never a final answer
    counts.emplace(std::string(cell::resultCodeName(code)), 0);
  }
  return counts;
}

void histogramText(std::string& out, const CycleHistogram& h) {
  constexpr std::string_view name = "pickcell_cycle_seconds";
  header(out, name, "histogram", "Time of a pick cycle from request to answer, since start.");
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < kCycleBucketsSeconds.size(); ++i) {
    cumulative += h.buckets[i];
    sample(out, "pickcell_cycle_seconds_bucket",
           "le=" + prometheusLabelValue(prometheusNumber(kCycleBucketsSeconds[i])),
           static_cast<double>(cumulative));
  }
  cumulative += h.buckets.back();
  sample(out, "pickcell_cycle_seconds_bucket", "le=\"+Inf\"", static_cast<double>(cumulative));
  sample(out, "pickcell_cycle_seconds_sum", "", h.sum_seconds);
  sample(out, "pickcell_cycle_seconds_count", "", static_cast<double>(h.count));
}

}  // namespace

void CycleStats::record(std::string_view result_name, std::optional<double> cycle_ms) {
  const std::lock_guard lock(mutex_);
  if (const auto it = counts_.find(result_name); it != counts_.end()) {
    ++it->second;
  } else {
    counts_.emplace(std::string(result_name), 1);
  }
  if (!cycle_ms || !std::isfinite(*cycle_ms) || *cycle_ms < 0) return;
  ring_[ring_next_] = *cycle_ms;
  ring_next_ = (ring_next_ + 1) % kCycleWindow;
  ring_size_ = std::min(ring_size_ + 1, kCycleWindow);
  const double seconds = *cycle_ms / 1000.0;
  const auto bound = std::lower_bound(kCycleBucketsSeconds.begin(), kCycleBucketsSeconds.end(),
                                      seconds);  // first bound >= value: "le" is inclusive
  ++histogram_.buckets[static_cast<std::size_t>(bound - kCycleBucketsSeconds.begin())];
  ++histogram_.count;
  histogram_.sum_seconds += seconds;
}

void CycleStats::fill(StatusSnapshot& out) const {
  std::vector<double> window;
  {
    const std::lock_guard lock(mutex_);
    out.counts.clear();
    for (const auto& [name, count] : counts_) out.counts.emplace(name, count);
    window.assign(ring_.begin(), ring_.begin() + static_cast<std::ptrdiff_t>(ring_size_));
    out.cycle_seconds = histogram_;
  }
  // Sorting happens outside the lock: the cycle thread never waits for it.
  out.window_cycles = window.size();
  out.p50_ms = percentile(window, 50);
  out.p99_ms = percentile(window, 99);
}

std::optional<double> percentile(std::vector<double>& values, double p) {
  if (values.empty()) return std::nullopt;
  // Nearest rank: the smallest value with at least p % of the values at or below it.
  const auto rank =
      static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(values.size())));
  const std::size_t index = std::clamp<std::size_t>(rank, 1, values.size()) - 1;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index),
                   values.end());
  return values[index];
}

std::string statusJson(const StatusSnapshot& s) {
  io::Document d = io::Document::object();
  d["version"] = textOrNull(s.version);
  d["state"] = std::string(cell::cellStateName(s.state));
  d["fault"] = s.fault == cell::ResultCode::kSuccess
                   ? io::Document(nullptr)
                   : io::Document(std::string(cell::resultCodeName(s.fault)));
  d["fault_reason"] = textOrNull(s.fault_reason);
  d["calibration"] = calibrationJson(s.calibration);
  io::Document counts = io::Document::object();
  std::uint64_t total = 0;
  for (const auto& [name, count] : s.counts) {
    counts[name] = count;
    total += count;
  }
  d["counts"] = counts;
  d["cycles"] = total;
  d["cycle_ms"] = {{"p50", numberOrNull(s.p50_ms)}, {"p99", numberOrNull(s.p99_ms)}};
  d["modbus_clients"] = s.modbus_clients;
  d["heartbeat"] = s.heartbeat;
  d["records_dropped"] = s.records_dropped;
  d["last_image"] = textOrNull(s.last_image);
  d["last_overlay"] = textOrNull(s.last_overlay);
  d["last_failures"] = s.last_failures;
  return io::json_write::toJson(d);
}

std::string prometheusText(const StatusSnapshot& s) {
  std::string out;
  header(out, "pickcell_cycles_total", "counter", "Requests answered since start, by result.");
  for (const auto& [name, count] : countsWithEveryCode(s)) {
    sample(out, "pickcell_cycles_total", "result=" + prometheusLabelValue(name),
           static_cast<double>(count));
  }
  histogramText(out, s.cycle_seconds);
  header(out, "pickcell_state", "gauge",
         "The state register: 0 booting, 1 ready, 2 busy, 3 fault.");
  sample(out, "pickcell_state", "", static_cast<double>(s.state));
  header(out, "pickcell_fault_code", "gauge",
         "The fault_code register: why the cell is in fault, as a result code; 0 for none.");
  sample(out, "pickcell_fault_code", "", static_cast<double>(s.fault));
  header(out, "pickcell_modbus_clients", "gauge", "Modbus/TCP clients connected now.");
  sample(out, "pickcell_modbus_clients", "", s.modbus_clients);
  header(out, "pickcell_records_dropped_total", "counter",
         "Cycle records not written because the writer was behind, since start.");
  sample(out, "pickcell_records_dropped_total", "", static_cast<double>(s.records_dropped));
  header(out, "pickcell_heartbeat", "gauge",
         "The heartbeat register (wraps at 65535); stalled means hung.");
  sample(out, "pickcell_heartbeat", "", s.heartbeat);
  return out;
}

std::string prometheusLabelValue(std::string_view value) {
  std::string out = "\"";
  for (const char c : value) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '"') {
      out += "\\\"";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string prometheusNumber(double value) {
  if (std::isnan(value)) return "NaN";
  if (std::isinf(value)) return value > 0 ? "+Inf" : "-Inf";
  return io::json_write::numberText(value);
}

}  // namespace pickcell::service
