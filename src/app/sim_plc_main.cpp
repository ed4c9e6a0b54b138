// pickcell-sim-plc: a simulated PLC. Connects to pickcelld over Modbus/TCP (libmodbus, a real
// client), triggers locate-and-pick cycles through the documented handshake and prints each
// setpoint. With --config (the daemon's configuration of a `sim` camera cell) it also prints the
// scene's truth beside each setpoint: base_T_camera * camera_T_target[k] * work_T_flange for the
// simulated frame k that matches, and the difference.
//
// Exit codes: 0 every cycle succeeded (and, with truth, within --max-error-mm/-deg), 1 a cycle
// failed or missed the truth, 2 usage or configuration error, 3 cannot talk to the service.
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cell/register_map.hpp"
#include "cell/word_codec.hpp"
#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "service/daemon_config.hpp"

namespace {

using namespace pickcell;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    R"(usage: pickcell-sim-plc [--host H] [--port P] [--cycles N] [--job J] [--config FILE]
                         [--interval-ms T] [--max-error-mm E] [--max-error-deg A]

A simulated PLC for pickcelld: waits for state ready, then runs N locate-and-pick requests
(command 1, job J) and prints each result. With --config FILE (the daemon's configuration of a
simulated cell) each setpoint is printed beside the scene's truth.

options:
  --host H          service address (default 127.0.0.1)
  --port P          Modbus/TCP port (default 1502)
  --cycles N        requests to run (default 5)
  --job J           value written to `job` (default: the first job of --config, else 1)
  --config FILE     pickcelld configuration: truth of a sim camera cell
  --interval-ms T   pause between requests (default 0)
  --connect-timeout-ms T  keep retrying the connection this long (default 15000)
  --max-error-mm E  with truth: a setpoint further than E mm is a failure (default 0.5)
  --max-error-deg A with truth: a rotation error beyond A deg is a failure (default 0.05)
)";

struct Options {
  std::string host = "127.0.0.1";
  int port = 1502;
  int cycles = 5;
  std::optional<int> job;
  std::string config;
  int interval_ms = 0;
  int connect_timeout_ms = 15000;
  double max_error_mm = 0.5;
  double max_error_deg = 0.05;
};

class Link {
 public:
  Link(const std::string& host, int port) : ctx_(modbus_new_tcp(host.c_str(), port)) {
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 2, 0);
    if (modbus_connect(ctx_) != 0) {
      error_ = modbus_strerror(errno);
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }
  ~Link() {
    if (ctx_ != nullptr) {
      modbus_close(ctx_);
      modbus_free(ctx_);
    }
  }
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  bool ok() const { return ctx_ != nullptr; }
  const std::string& error() const { return error_; }

  std::optional<std::vector<std::uint16_t>> read(int address, int count) {
    std::vector<std::uint16_t> words(static_cast<std::size_t>(count));
    if (modbus_read_registers(ctx_, address, count, words.data()) != count) {
      error_ = modbus_strerror(errno);
      return std::nullopt;
    }
    return words;
  }
  bool write(int address, const std::vector<std::uint16_t>& words) {
    if (modbus_write_registers(ctx_, address, static_cast<int>(words.size()), words.data()) !=
        static_cast<int>(words.size())) {
      error_ = modbus_strerror(errno);
      return false;
    }
    return true;
  }

 private:
  modbus_t* ctx_ = nullptr;
  std::string error_;
};

struct Format {
  cell::ValueEncoding encoding = cell::ValueEncoding::kFloat32;
  cell::WordOrder order = cell::WordOrder::kAbcd;
  geometry::PoseConvention convention = geometry::PoseConvention::kXyzMmRpyDeg;
  std::vector<cell::PoseField> fields;
};

std::string fixed(double v, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, v);
  return buffer;
}

std::string poseText(const std::vector<double>& values, const Format& f) {
  std::string text;
  for (std::size_t i = 0; i < values.size(); ++i) {
    text += (i ? " " : "") + f.fields[i].name + " " + fixed(values[i], 3);
  }
  return text;
}

bool parseOptions(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    auto next = [&] { return std::string(argv[++i]); };
    try {
      if (a == "-h" || a == "--help") {
        std::cout << kUsage;
        std::exit(0);
      } else if (a == "--host" && has_value) {
        o->host = next();
      } else if (a == "--port" && has_value) {
        o->port = std::stoi(next());
      } else if (a == "--cycles" && has_value) {
        o->cycles = std::stoi(next());
      } else if (a == "--job" && has_value) {
        o->job = std::stoi(next());
      } else if (a == "--config" && has_value) {
        o->config = next();
      } else if (a == "--interval-ms" && has_value) {
        o->interval_ms = std::stoi(next());
      } else if (a == "--connect-timeout-ms" && has_value) {
        o->connect_timeout_ms = std::stoi(next());
      } else if (a == "--max-error-mm" && has_value) {
        o->max_error_mm = std::stod(next());
      } else if (a == "--max-error-deg" && has_value) {
        o->max_error_deg = std::stod(next());
      } else {
        std::cerr << "pickcell-sim-plc: unknown or incomplete option '" << a << "'\n" << kUsage;
        return false;
      }
    } catch (const std::exception&) {
      std::cerr << "pickcell-sim-plc: option " << a << " needs a number\n";
      return false;
    }
  }
  if (o->port < 1 || o->port > 65535 || o->cycles < 0 ||
      (o->job && (*o->job < 0 || *o->job > 65535))) {
    std::cerr << "pickcell-sim-plc: --port 1..65535, --cycles >= 0, --job 0..65535\n";
    return false;
  }
  return true;
}

// --config: the scene's truth, one setpoint per simulated pose (empty: none to compare with).
// Also picks the job when --job is not given. False on a configuration error (printed).
bool loadTruth(Options* opt, std::vector<geometry::Transform>* truth) {
  if (opt->config.empty()) return true;
  try {
    const service::DaemonConfig config = service::loadDaemonConfig(opt->config);
    if (!opt->job) opt->job = config.jobs.front().id;
    *truth = service::simulatedSetpoints(config, static_cast<std::uint16_t>(*opt->job));
    if (truth->empty()) {
      std::cout << "note: no truth available (not a sim camera cell, or job " << *opt->job
                << " not configured)\n";
    }
    return true;
  } catch (const InputError& e) {
    std::cerr << "pickcell-sim-plc: " << e.what() << "\n";
    return false;
  }
}

// Like a real PLC, keeps trying to connect while the service starts up. Null if it never answers.
std::unique_ptr<Link> connectWithRetry(const Options& opt) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(opt.connect_timeout_ms);
  auto link = std::make_unique<Link>(opt.host, opt.port);
  while (!link->ok() && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    link = std::make_unique<Link>(opt.host, opt.port);
  }
  if (!link->ok()) {
    std::cerr << "pickcell-sim-plc: cannot connect to " << opt.host << ":" << opt.port << ": "
              << link->error() << "\n";
    return nullptr;
  }
  return link;
}

// The status block once the service has left booting (or after 15 s); nullopt if a read failed.
std::optional<std::vector<std::uint16_t>> waitUntilBooted(Link& link) {
  const auto deadline = Clock::now() + std::chrono::seconds(15);
  for (;;) {
    auto status = link.read(cell::reg::kStatusBase, cell::reg::kStatusEnd - cell::reg::kStatusBase);
    if (!status) {
      std::cerr << "pickcell-sim-plc: status read failed: " << link.error() << "\n";
      return std::nullopt;
    }
    if ((*status)[cell::reg::kState] != static_cast<std::uint16_t>(cell::CellState::kBooting) ||
        Clock::now() > deadline) {
      return status;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

// The PLC learns the value format from the status block, as a real one would check it.
Format formatOf(const std::vector<std::uint16_t>& s) {
  Format format;
  format.encoding = static_cast<cell::ValueEncoding>(s[cell::reg::kValueEncoding]);
  format.order = static_cast<cell::WordOrder>(s[cell::reg::kWordOrder]);
  for (geometry::PoseConvention c : geometry::allPoseConventions()) {
    if (cell::poseConventionCode(c) == s[cell::reg::kPoseConvention]) format.convention = c;
  }
  format.fields = cell::poseFields(format.convention);
  return format;
}

void printStatus(const Options& opt, const std::vector<std::uint16_t>& s, const Format& format) {
  const auto state = static_cast<cell::CellState>(s[cell::reg::kState]);
  std::cout << "pickcelld at " << opt.host << ":" << opt.port << ": map version "
            << s[cell::reg::kMapVersion] << ", state " << cell::cellStateName(state)
            << ", fault_code " << s[cell::reg::kFaultCode] << ", "
            << cell::valueEncodingName(format.encoding) << " " << cell::wordOrderName(format.order)
            << " " << geometry::conventionName(format.convention) << ", heartbeat "
            << s[cell::reg::kHeartbeat] << "\n";
}

// command, job, robot_* (a home pose; locate-and-pick with a fixed camera does not use it), and
// request_id last, all in one write: the service sees the whole request at once.
std::vector<std::uint16_t> requestWords(std::uint16_t job, std::uint16_t request_id,
                                        const Format& format) {
  std::vector<std::uint16_t> words = {static_cast<std::uint16_t>(cell::Command::kLocateAndPick),
                                      job};
  const std::vector<double> home =
      geometry::toValues(format.convention, geometry::fromXyzMmRpyDeg({400, 0, 500, 180, 0, 0}));
  for (std::size_t i = 0; i < home.size(); ++i) {
    const cell::Words w = cell::encodeReal(home[i], format.encoding, format.order,
                                           cell::scaledStep(format.fields[i].unit))
                              .words;
    words.insert(words.end(), w.begin(), w.end());
  }
  words.push_back(request_id);
  return words;
}

// Polls the result block until it answers `request_id`; nullopt after a failed read or 10 s.
std::optional<std::vector<std::uint16_t>> awaitAnswer(Link& link, std::uint16_t request_id,
                                                      Clock::time_point start) {
  for (;;) {
    auto block = link.read(cell::reg::kResultBase, cell::reg::kResultEnd - cell::reg::kResultBase);
    if (!block) {
      std::cerr << "pickcell-sim-plc: result read failed: " << link.error() << "\n";
      return std::nullopt;
    }
    if ((*block)[0] == request_id) return block;
    if (Clock::now() - start > std::chrono::seconds(10)) {
      std::cerr << "pickcell-sim-plc: no answer to request " << request_id << " in 10 s\n";
      return std::nullopt;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

std::vector<double> decodeSetpoint(const std::vector<std::uint16_t>& r, const Format& format) {
  std::vector<double> values;
  for (int i = 0; i < cell::reg::kPoseValues; ++i) {
    const std::size_t at =
        static_cast<std::size_t>(cell::reg::kSetpoint - cell::reg::kResultBase + 2 * i);
    values.push_back(
        cell::decodeReal({r[at], r[at + 1]}, format.encoding, format.order,
                         cell::scaledStep(format.fields[static_cast<std::size_t>(i)].unit)));
  }
  return values;
}

// The setpoint as a pose; nullopt (printed) when the values are not one.
std::optional<geometry::Transform> setpointPose(const std::vector<double>& values,
                                                const Format& format) {
  try {
    return geometry::fromValues(format.convention, values);
  } catch (const std::invalid_argument& e) {
    std::cout << "  setpoint is not a valid pose: " << e.what() << "\n";
    return std::nullopt;
  }
}

// Prints the truth beside the setpoint; true if it is within --max-error-mm/-deg.
bool matchesTruth(const geometry::Transform& base_T_flange,
                  const std::vector<geometry::Transform>& truth, const Format& format,
                  const Options& opt) {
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
  const bool good = dt <= opt.max_error_mm && dr <= opt.max_error_deg;
  std::cout << "  truth    " << poseText(geometry::toValues(format.convention, truth[best]), format)
            << "  (sim pose " << best << ")\n"
            << "  error    " << fixed(dt, 4) << " mm, " << fixed(dr, 4) << " deg"
            << (good ? "" : "  <-- beyond the limit") << "\n";
  return good;
}

enum class Cycle { kGood, kFailed, kLinkLost };

struct Session {
  const Options& opt;
  const std::vector<geometry::Transform>& truth;
  const Format& format;
  Link& link;
  std::uint16_t job = 1;
};

// Cycle k: one request, its answer and, with truth, the comparison.
Cycle runCycle(const Session& s, int k, std::uint16_t request_id) {
  const auto start = Clock::now();
  if (!s.link.write(cell::reg::kCommand, requestWords(s.job, request_id, s.format))) {
    std::cerr << "pickcell-sim-plc: request write failed: " << s.link.error() << "\n";
    return Cycle::kLinkLost;
  }
  const std::optional<std::vector<std::uint16_t>> answer = awaitAnswer(s.link, request_id, start);
  if (!answer) return Cycle::kLinkLost;
  const std::vector<std::uint16_t>& r = *answer;
  const double latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  const auto code =
      static_cast<cell::ResultCode>(r[cell::reg::kResultCode - cell::reg::kResultBase]);
  std::cout << "cycle " << k << " request " << request_id << ": " << cell::resultCodeName(code)
            << " (" << static_cast<int>(code) << "), "
            << r[cell::reg::kCycleTimeMs - cell::reg::kResultBase] << " ms in the service, "
            << fixed(latency_ms, 1) << " ms request to answer\n";
  if (code != cell::ResultCode::kSuccess) return Cycle::kFailed;
  const std::vector<double> values = decodeSetpoint(r, s.format);
  std::cout << "  setpoint " << poseText(values, s.format) << "\n";
  if (s.truth.empty()) return Cycle::kGood;
  const std::optional<geometry::Transform> base_T_flange = setpointPose(values, s.format);
  if (!base_T_flange) return Cycle::kFailed;
  return matchesTruth(*base_T_flange, s.truth, s.format, s.opt) ? Cycle::kGood : Cycle::kFailed;
}

// Runs --cycles requests; the number that failed, or nullopt when the service stopped answering.
std::optional<int> runCycles(const Session& s) {
  const auto first_id = s.link.read(cell::reg::kRequestId, 1);
  if (!first_id) {
    std::cerr << "pickcell-sim-plc: request_id read failed: " << s.link.error() << "\n";
    return std::nullopt;
  }
  std::uint16_t request_id = (*first_id)[0];
  int failures = 0;
  for (int k = 1; k <= s.opt.cycles; ++k) {
    request_id = static_cast<std::uint16_t>(request_id + 1);
    const Cycle cycle = runCycle(s, k, request_id);
    if (cycle == Cycle::kLinkLost) return std::nullopt;
    if (cycle == Cycle::kFailed) ++failures;
    // Between requests, whatever the cycle's outcome (usage: "pause between requests").
    if (s.opt.interval_ms > 0 && k < s.opt.cycles) {
      std::this_thread::sleep_for(std::chrono::milliseconds(s.opt.interval_ms));
    }
  }
  return failures;
}

void printSummary(Link& link, std::uint16_t heartbeat_start, Clock::time_point heartbeat_time,
                  int cycles, int failures) {
  if (const auto end_status = link.read(cell::reg::kHeartbeat, 1)) {
    const double seconds = std::chrono::duration<double>(Clock::now() - heartbeat_time).count();
    std::cout << "heartbeat " << heartbeat_start << " -> " << (*end_status)[0] << " in "
              << fixed(seconds, 2) << " s\n";
  }
  std::cout << (cycles - failures) << " of " << cycles << " cycles good\n";
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (!parseOptions(argc, argv, &opt)) return 2;
  std::vector<geometry::Transform> truth;
  if (!loadTruth(&opt, &truth)) return 2;
  const std::unique_ptr<Link> link = connectWithRetry(opt);
  if (!link) return 3;
  const std::optional<std::vector<std::uint16_t>> status = waitUntilBooted(*link);
  if (!status) return 3;
  const Format format = formatOf(*status);
  printStatus(opt, *status, format);
  const std::uint16_t heartbeat_start = (*status)[cell::reg::kHeartbeat];
  const auto heartbeat_time = Clock::now();
  const Session session{opt, truth, format, *link, static_cast<std::uint16_t>(opt.job.value_or(1))};
  const std::optional<int> failures = runCycles(session);
  if (!failures) return 3;
  printSummary(*link, heartbeat_start, heartbeat_time, opt.cycles, *failures);
  return *failures == 0 ? 0 : 1;
}
