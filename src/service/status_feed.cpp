#include "service/status_feed.hpp"

#include <utility>

#include "calibration/verdict.hpp"
#include "cell/solve_worker.hpp"

namespace pickcell::service {
namespace {

CalibrationStatus calibrationStatus(const std::optional<cell::CellCalibration>& calibration,
                                    const std::string& verdict) {
  CalibrationStatus status;
  if (!calibration) return status;
  status.active = true;
  status.sigma_mm = calibration->sigma_mm;
  status.sigma_deg = calibration->sigma_deg;
  status.file = calibration->file;
  status.created = calibration->created;  // empty (null on the page) for files without it
  status.verdict = verdict;
  return status;
}

bool isCommand(const cell::CycleResult& result, cell::Command command) {
  return result.command == static_cast<std::uint16_t>(command);
}

}  // namespace

std::string verdictText(std::uint16_t verdict_register) {
  for (const calibration::Verdict verdict : calibration::allVerdicts()) {
    if (static_cast<std::uint16_t>(verdict) == verdict_register) {
      return std::string(calibration::verdictName(verdict));
    }
  }
  return {};
}

StatusFeed::StatusFeed(const cell::RegisterBank& bank, std::function<int()> modbus_clients)
    : bank_(bank), modbus_clients_(std::move(modbus_clients)) {}

void StatusFeed::onStatus(cell::CellState state, const std::string& text) {
  std::string reason;
  if (state == cell::CellState::kFault) {
    // "fault: camera_fault: grab timed out" -> "grab timed out"; the code is the register's.
    constexpr std::string_view kPrefix = "fault: ";
    reason = text.rfind(kPrefix, 0) == 0 ? text.substr(kPrefix.size()) : text;
    const auto colon = reason.find(": ");
    reason = colon == std::string::npos ? std::string() : reason.substr(colon + 2);
  }
  const std::lock_guard lock(mutex_);
  fault_reason_ = std::move(reason);
}

void StatusFeed::onCycleDone(const cell::CycleOutcome& outcome,
                             const std::optional<cell::CellCalibration>& in_service,
                             std::uint16_t verdict_register) {
  const cell::CycleResult& r = outcome.result;
  // Only picks are cycles in the time statistics; busy answers and commissioning commands
  // (a solve is answered at once) would mix other durations in.
  const bool timed =
      isCommand(r, cell::Command::kLocateAndPick) && r.code != cell::ResultCode::kBusy;
  cycle_stats_.record(cell::resultCodeName(r.code),
                      timed ? std::optional<double>(r.cycle_time_ms) : std::nullopt);
  if (r.code != cell::ResultCode::kSuccess) return;
  if (isCommand(r, cell::Command::kAccept) || isCommand(r, cell::Command::kAcceptOverride)) {
    setCalibration(in_service, verdictText(verdict_register));
  } else if (isCommand(r, cell::Command::kRollback)) {
    setCalibration(in_service, "");  // the previous one's verdict was not kept
  }
}

void StatusFeed::setCalibration(const std::optional<cell::CellCalibration>& calibration,
                                const std::string& verdict) {
  CalibrationStatus status = calibrationStatus(calibration, verdict);
  const std::lock_guard lock(mutex_);
  calibration_ = std::move(status);
}

void StatusFeed::reloadCalibration(const std::optional<cell::CellCalibration>& calibration) {
  CalibrationStatus status = calibrationStatus(calibration, "");
  const std::lock_guard lock(mutex_);
  if (status.active && calibration_.active && status.file == calibration_.file &&
      status.created == calibration_.created && status.sigma_mm == calibration_.sigma_mm &&
      status.sigma_deg == calibration_.sigma_deg) {
    status.verdict = calibration_.verdict;
  }
  calibration_ = std::move(status);
}

void StatusFeed::setRecordsSource(std::function<RecordsStatus()> source) {
  const std::lock_guard lock(mutex_);
  records_ = std::move(source);
}

void StatusFeed::setVersion(const std::string& version) {
  const std::lock_guard lock(mutex_);
  version_ = version;
}

StatusSnapshot StatusFeed::snapshot() const {
  StatusSnapshot s;
  const std::vector<std::uint16_t> words = bank_.snapshot();  // one short copy under its lock
  s.state = static_cast<cell::CellState>(words[cell::reg::kState]);
  s.fault = static_cast<cell::ResultCode>(words[cell::reg::kFaultCode]);
  s.heartbeat = words[cell::reg::kHeartbeat];
  s.modbus_clients = modbus_clients_ ? modbus_clients_() : 0;
  cycle_stats_.fill(s);
  std::function<RecordsStatus()> records;
  {
    const std::lock_guard lock(mutex_);
    s.calibration = calibration_;
    if (s.state == cell::CellState::kFault) s.fault_reason = fault_reason_;
    s.version = version_;
    records = records_;
  }
  if (records) {
    RecordsStatus r = records();
    s.records_dropped = r.dropped;
    s.last_image = std::move(r.last_image);
    s.last_overlay = std::move(r.last_overlay);
    s.last_failures = std::move(r.last_failures);
  }
  return s;
}

std::unique_ptr<HttpStatusServer> openStatusServer(const StatusServerSettings& settings,
                                                   const StatusFeed& feed, Logger& log) {
  if (settings.port == 0) {
    log.info("status page: off (http.port 0)");
    return nullptr;
  }
  HttpStatusOptions options;
  options.bind = settings.bind;
  options.port = settings.port;
  options.allowed_clients = settings.allowed_clients;
  if (!settings.state_directory.empty()) {
    options.records_directory = settings.state_directory / "records";
    // Commissioning's accept puts the accepted calibration's report there (solve_worker.hpp).
    options.report_directory = cell::reportDirectories(settings.state_directory).active;
  }
  try {
    return std::make_unique<HttpStatusServer>(std::move(options),
                                              [&feed] { return feed.snapshot(); });
  } catch (const HttpStatusError& e) {
    log.error(std::string("status page off: ") + e.what());
    return nullptr;
  }
}

}  // namespace pickcell::service
