#include "service/sim_plc.hpp"

#include <cstdio>
#include <thread>

#include "io/errors.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::service {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr auto kBootWait = std::chrono::seconds(15);
constexpr auto kAnswerTimeout = std::chrono::seconds(10);
constexpr std::uint16_t kResultCount = cell::reg::kResultEnd - cell::reg::kResultBase;

std::size_t resultAt(std::uint16_t address) {
  return static_cast<std::size_t>(address - cell::reg::kResultBase);
}

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Like a real PLC, keeps trying to connect while the service starts up.
std::unique_ptr<drivers::ModbusClient> connectWithRetry(const SimPlcOptions& options) {
  drivers::ModbusClientConfig config;
  config.host = options.host.value_or(kSimPlcDefaultHost);
  config.port = static_cast<std::uint16_t>(options.port.value_or(kSimPlcDefaultPort));
  auto client = std::make_unique<drivers::ModbusClient>(config);
  const auto deadline = Clock::now() + milliseconds(options.connect_timeout_ms);
  while (!client->connect()) {
    if (Clock::now() >= deadline) {
      throw PlcLinkLost("no connection to pickcelld within " +
                        std::to_string(options.connect_timeout_ms) + " ms: " + client->lastError());
    }
    std::this_thread::sleep_for(milliseconds(100));
  }
  return client;
}

// The status block once the service has left booting (or after 15 s).
std::vector<std::uint16_t> waitUntilBooted(drivers::ModbusClient& client) {
  const auto deadline = Clock::now() + kBootWait;
  for (;;) {
    auto status = client.readHoldingRegisters(cell::reg::kStatusBase,
                                              cell::reg::kStatusEnd - cell::reg::kStatusBase);
    if (!status) throw PlcLinkLost("status read failed: " + client.lastError());
    if ((*status)[cell::reg::kState] != static_cast<std::uint16_t>(cell::CellState::kBooting) ||
        Clock::now() > deadline) {
      return *status;
    }
    std::this_thread::sleep_for(milliseconds(50));
  }
}

void printStatus(const SimPlcOptions& options, const PlcLink& link, std::ostream& out) {
  const std::vector<std::uint16_t>& s = link.status();
  const ValueFormat& format = link.format();
  const auto state = static_cast<cell::CellState>(s[cell::reg::kState]);
  out << "pickcelld at " << options.host.value_or(kSimPlcDefaultHost) << ":"
      << options.port.value_or(kSimPlcDefaultPort) << ": map version " << s[cell::reg::kMapVersion]
      << ", state " << cell::cellStateName(state) << ", fault_code " << s[cell::reg::kFaultCode]
      << ", " << cell::valueEncodingName(format.encoding) << " "
      << cell::wordOrderName(format.order) << " " << geometry::conventionName(format.convention)
      << ", heartbeat " << s[cell::reg::kHeartbeat] << "\n";
}

// Prints the truth beside the setpoint; true if it is within --max-error-mm/-deg.
bool matchesTruth(const geometry::Transform& base_T_flange,
                  const std::vector<geometry::Transform>& truth, const ValueFormat& format,
                  const SimPlcOptions& options, std::ostream& out) {
  // The frame the service grabbed: the simulated pose whose setpoint is nearest.
  std::size_t best = 0;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    if (geometry::translationDistance(truth[i], base_T_flange) <
        geometry::translationDistance(truth[best], base_T_flange)) {
      best = i;
    }
  }
  const double dt = geometry::translationDistance(truth[best], base_T_flange);
  const double dr = geometry::rotationAngleDeg(truth[best], base_T_flange);
  const bool good = dt <= options.max_error_mm && dr <= options.max_error_deg;
  out << "  truth    " << poseText(geometry::toValues(format.convention, truth[best]), format)
      << "  (sim pose " << best << ")\n"
      << "  error    " << fixed(dt, 4) << " mm, " << fixed(dr, 4) << " deg"
      << (good ? "" : "  <-- beyond the limit") << "\n";
  return good;
}

// Cycle k: one request, its answer and, with truth, the comparison. True if it was good.
bool runCycle(PlcLink& link, const SimPlcOptions& options, std::uint16_t job,
              const std::vector<geometry::Transform>& truth, int k, std::ostream& out) {
  const PlcAnswer answer = link.request(cell::Command::kLocateAndPick, job, homePose());
  out << "cycle " << k << " request " << answer.request_id << ": "
      << cell::resultCodeName(answer.code) << " (" << static_cast<int>(answer.code) << "), "
      << answer.cycle_time_ms << " ms in the service, " << fixed(answer.latency_ms, 1)
      << " ms request to answer\n";
  if (answer.code != cell::ResultCode::kSuccess) return false;
  const std::vector<double> values = link.poseValues(answer.result, resultAt(cell::reg::kSetpoint));
  out << "  setpoint " << poseText(values, link.format()) << "\n";
  if (truth.empty()) return true;
  geometry::Transform base_T_flange;
  try {
    base_T_flange = geometry::fromValues(link.format().convention, values);
  } catch (const std::invalid_argument& e) {
    out << "  setpoint is not a valid pose: " << e.what() << "\n";
    return false;
  }
  return matchesTruth(base_T_flange, truth, link.format(), options, out);
}

// --config: the scene's truth, one setpoint per simulated pose (empty: none to compare with).
// Also picks the job when --job is not given. Throws pickcell::InputError.
std::vector<geometry::Transform> loadTruth(SimPlcOptions& options, std::ostream& out) {
  if (options.config.empty()) return {};
  const DaemonConfig config = loadDaemonConfig(options.config);
  useConfiguredEndpoint(options, config.modbus, config.file.string());
  if (!options.job) options.job = config.jobs.front().id;
  std::vector<geometry::Transform> truth =
      simulatedSetpoints(config, static_cast<std::uint16_t>(*options.job));
  if (truth.empty()) {
    out << "note: no truth available (not a sim camera cell, or job " << *options.job
        << " not configured)\n";
  }
  return truth;
}

// The heartbeat line is left out when the read fails: the cycles' verdict stands without it.
void printSummary(PlcLink& link, int cycles, int failures, std::ostream& out) {
  try {
    const std::uint16_t heartbeat_start = link.status()[cell::reg::kHeartbeat];
    const std::uint16_t heartbeat_end = link.read(cell::reg::kHeartbeat, 1, "heartbeat")[0];
    const double seconds = std::chrono::duration<double>(Clock::now() - link.statusTime()).count();
    out << "heartbeat " << heartbeat_start << " -> " << heartbeat_end << " in " << fixed(seconds, 2)
        << " s\n";
  } catch (const PlcLinkLost&) {
  }
  out << (cycles - failures) << " of " << cycles << " cycles good\n";
}

}  // namespace

ValueFormat formatOf(const std::vector<std::uint16_t>& status) {
  ValueFormat format;
  format.encoding = static_cast<cell::ValueEncoding>(status[cell::reg::kValueEncoding]);
  format.order = static_cast<cell::WordOrder>(status[cell::reg::kWordOrder]);
  for (geometry::PoseConvention c : geometry::allPoseConventions()) {
    if (cell::poseConventionCode(c) == status[cell::reg::kPoseConvention]) format.convention = c;
  }
  format.fields = cell::poseFields(format.convention);
  return format;
}

PlcLink::PlcLink(std::unique_ptr<drivers::ModbusClient> client, std::vector<std::uint16_t> status)
    : client_(std::move(client)),
      status_(std::move(status)),
      status_time_(Clock::now()),
      format_(formatOf(status_)) {}

std::vector<std::uint16_t> PlcLink::read(std::uint16_t address, std::uint16_t count,
                                         const std::string& what) {
  auto words = client_->readHoldingRegisters(address, count);
  if (!words) throw PlcLinkLost(what + " read failed: " + client_->lastError());
  return *words;
}

std::vector<std::uint16_t> PlcLink::poseWords(const geometry::Transform& base_T_flange) const {
  const std::vector<double> values = geometry::toValues(format_.convention, base_T_flange);
  std::vector<std::uint16_t> words;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const cell::Words w = cell::encodeReal(values[i], format_.encoding, format_.order,
                                           cell::scaledStep(format_.fields[i].unit))
                              .words;
    words.insert(words.end(), w.begin(), w.end());
  }
  return words;
}

std::vector<double> PlcLink::poseValues(const std::vector<std::uint16_t>& words,
                                        std::size_t at) const {
  std::vector<double> values;
  for (std::size_t i = 0; i < static_cast<std::size_t>(cell::reg::kPoseValues); ++i) {
    values.push_back(real(words, at + 2 * i, format_.fields[i].unit));
  }
  return values;
}

double PlcLink::real(const std::vector<std::uint16_t>& words, std::size_t at,
                     const std::string& unit) const {
  return cell::decodeReal({words.at(at), words.at(at + 1)}, format_.encoding, format_.order,
                          cell::scaledStep(unit));
}

// command, job, robot_* and request_id last, all in one write: the service sees the whole
// request at once. Then the result block until response_id answers this request.
PlcAnswer PlcLink::request(cell::Command command, std::uint16_t job,
                           const std::vector<std::uint16_t>& robot_words) {
  if (!request_id_) request_id_ = read(cell::reg::kRequestId, 1, "request_id")[0];
  PlcAnswer answer;
  // 65535 wraps to 1: 0 is never a request.
  answer.request_id = static_cast<std::uint16_t>(*request_id_ % 0xFFFF + 1);
  std::vector<std::uint16_t> words = {static_cast<std::uint16_t>(command), job};
  words.insert(words.end(), robot_words.begin(), robot_words.end());
  words.push_back(answer.request_id);
  const auto start = Clock::now();
  if (!client_->writeRegisters(cell::reg::kCommand, words)) {
    throw PlcLinkLost("request write failed: " + client_->lastError());
  }
  request_id_ = answer.request_id;
  for (;;) {
    answer.result = read(cell::reg::kResultBase, kResultCount, "result");
    if (answer.result[0] == answer.request_id) break;
    if (Clock::now() - start > kAnswerTimeout) {
      throw PlcLinkLost("no answer to request " + std::to_string(answer.request_id) + " in 10 s");
    }
    std::this_thread::sleep_for(milliseconds(2));
  }
  answer.latency_ms = msSince(start);
  answer.code = static_cast<cell::ResultCode>(answer.result[resultAt(cell::reg::kResultCode)]);
  answer.cycle_time_ms = answer.result[resultAt(cell::reg::kCycleTimeMs)];
  answer.rms_px = real(answer.result, resultAt(cell::reg::kReprojectionRms), "px");
  return answer;
}

void useConfiguredEndpoint(SimPlcOptions& options, const ModbusSettings& modbus,
                           const std::string& file) {
  if (!options.host) options.host = modbus.bind == "0.0.0.0" ? kSimPlcDefaultHost : modbus.bind;
  if (options.port) return;
  if (modbus.port == 0) {
    throw InputError(file, 0, "modbus.port",
                     "is 0 (any free port), which only the daemon's log names; give --port");
  }
  options.port = modbus.port;
}

std::unique_ptr<PlcLink> connectToCell(const SimPlcOptions& options, std::ostream& out) {
  std::unique_ptr<drivers::ModbusClient> client;
  try {
    client = connectWithRetry(options);
  } catch (const drivers::ModbusClientError& e) {
    throw PlcLinkLost(e.what());
  }
  std::vector<std::uint16_t> status = waitUntilBooted(*client);
  auto link = std::make_unique<PlcLink>(std::move(client), std::move(status));
  printStatus(options, *link, out);
  return link;
}

std::string fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string poseText(const std::vector<double>& values, const ValueFormat& format) {
  std::string text;
  for (std::size_t i = 0; i < values.size(); ++i) {
    text += (i ? " " : "") + format.fields[i].name + " " + fixed(values[i], 3);
  }
  return text;
}

std::optional<geometry::Transform> poseOf(const std::vector<double>& values,
                                          const ValueFormat& format) {
  try {
    return geometry::fromValues(format.convention, values);
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
}

geometry::Transform homePose() {
  return geometry::fromXyzMmRpyDeg({400, 0, 500, 180, 0, 0});
}

int runPickCycles(PlcLink& link, const SimPlcOptions& options, std::uint16_t job,
                  const std::vector<geometry::Transform>& truth, std::ostream& out) {
  int failures = 0;
  for (int k = 1; k <= options.cycles; ++k) {
    if (!runCycle(link, options, job, truth, k, out)) ++failures;
    // Between requests, whatever the cycle's outcome (usage: "pause between requests").
    if (options.interval_ms > 0 && k < options.cycles) {
      std::this_thread::sleep_for(milliseconds(options.interval_ms));
    }
  }
  return failures;
}

int runSimPlc(SimPlcOptions options, std::ostream& out, std::ostream& err) {
  std::vector<geometry::Transform> truth;
  try {
    truth = loadTruth(options, out);
  } catch (const InputError& e) {
    err << "pickcell-sim-plc: error: " << e.what() << "\n";
    return kSimPlcExitUsage;
  }
  try {
    const std::unique_ptr<PlcLink> link = connectToCell(options, out);
    const auto job = static_cast<std::uint16_t>(options.job.value_or(1));
    const int failures = runPickCycles(*link, options, job, truth, out);
    printSummary(*link, options.cycles, failures, out);
    return failures == 0 ? kSimPlcExitOk : kSimPlcExitFailed;
  } catch (const PlcLinkLost& e) {
    err << "pickcell-sim-plc: error: " << e.what() << "\n";
    return kSimPlcExitLinkLost;
  }
}

}  // namespace pickcell::service
