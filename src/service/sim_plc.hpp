// The simulated PLC of pickcell-sim-plc: talks to pickcelld over Modbus/TCP (drivers::ModbusClient)
// through the documented handshake, as a robot program would, and compares what the cell answers
// with the simulated scene's truth. This file holds the link (status, value format, requests and
// answers) and the pick cycles; sim_commissioning.hpp the commissioning robot program.
//
// Pick cycles (runSimPlc): waits for the cell to leave booting, then runs --cycles
// locate-and-pick requests and prints each setpoint; with --config (the daemon's configuration of
// a `sim` camera cell) beside base_T_camera * camera_T_target[k] * work_T_flange for the frame k
// that matches, and the difference.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cell/register_map.hpp"
#include "cell/word_codec.hpp"
#include "geometry/pose_convention.hpp"
#include "geometry/transform.hpp"
#include "modbus/modbus_client.hpp"

namespace pickcell::service {

/// Exit codes of pickcell-sim-plc.
constexpr int kSimPlcExitOk = 0;        ///< every step succeeded (and matched the truth)
constexpr int kSimPlcExitFailed = 1;    ///< a step failed or missed the truth
constexpr int kSimPlcExitUsage = 2;     ///< usage or configuration error
constexpr int kSimPlcExitLinkLost = 3;  ///< cannot talk to the service

/// Where pickcelld is reached when neither --host/--port nor a configuration say.
constexpr const char* kSimPlcDefaultHost = "127.0.0.1";
constexpr int kSimPlcDefaultPort = 1502;

struct SimPlcOptions {
  /// pickcelld's address; unset: the configuration's modbus.bind / modbus.port with `config`
  /// (useConfiguredEndpoint), else kSimPlcDefaultHost / kSimPlcDefaultPort.
  std::optional<std::string> host;
  std::optional<int> port;
  int cycles = 5;          ///< locate-and-pick requests
  std::optional<int> job;  ///< default: the first job of `config`, else 1
  std::string config;      ///< pickcelld configuration of a sim cell: the truth; "" none
  int interval_ms = 0;     ///< pause between pick requests
  int connect_timeout_ms = 15000;
  double max_error_mm = 0.5;  ///< a setpoint further from the truth is a failure
  double max_error_deg = 0.05;
  // --commission (sim_commissioning.hpp)
  bool commission = false;
  std::optional<int> captures;            ///< samples to record; default commissioning.plan.count
  double max_calibration_error_mm = 0.2;  ///< accepted base_T_camera against the truth
  double max_calibration_error_deg = 0.02;
  int solve_timeout_s = 120;
};

/// The service stopped answering: a read or write failed, or an answer did not come in time.
class PlcLinkLost : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// How the cell encodes 32-bit values and poses, as its status block announces it.
struct ValueFormat {
  cell::ValueEncoding encoding = cell::ValueEncoding::kFloat32;
  cell::WordOrder order = cell::WordOrder::kAbcd;
  geometry::PoseConvention convention = geometry::PoseConvention::kXyzMmRpyDeg;
  std::vector<cell::PoseField> fields;  ///< names and units of the six pose values
};

/// The format from the status block (registers 0..8), as a real PLC checks it at start.
ValueFormat formatOf(const std::vector<std::uint16_t>& status);

/// One answered request: the result block (100..118) once response_id equals its request_id.
struct PlcAnswer {
  std::uint16_t request_id = 0;
  cell::ResultCode code = cell::ResultCode::kPending;
  std::vector<std::uint16_t> result;  ///< the result block, result[0] = response_id
  double latency_ms = 0;              ///< request written to answer read
  std::uint16_t cycle_time_ms = 0;    ///< the cell's own cycle_time_ms
  double rms_px = 0;                  ///< reprojection_rms_px
};

/// The PLC's side of the handshake over one connection. Every method throws PlcLinkLost when the
/// service stops answering.
class PlcLink {
 public:
  PlcLink(std::unique_ptr<drivers::ModbusClient> client, std::vector<std::uint16_t> status);

  const ValueFormat& format() const { return format_; }
  /// The status block read when the cell had left booting, and when it was read.
  const std::vector<std::uint16_t>& status() const { return status_; }
  std::chrono::steady_clock::time_point statusTime() const { return status_time_; }

  /// FC03 of `count` registers; `what` names them in the PlcLinkLost message.
  std::vector<std::uint16_t> read(std::uint16_t address, std::uint16_t count,
                                  const std::string& what);
  /// The six pose values encoded as the cell's robot_* registers (12 words).
  std::vector<std::uint16_t> poseWords(const geometry::Transform& base_T_flange) const;
  /// Decodes six pose values (12 words) starting at words[at].
  std::vector<double> poseValues(const std::vector<std::uint16_t>& words, std::size_t at) const;
  /// Decodes one 32-bit value in `unit` (for the scaled_int32 step) at words[at].
  double real(const std::vector<std::uint16_t>& words, std::size_t at,
              const std::string& unit) const;

  /// Writes command, job, robot_* (`robot_words`, 12 words as poseWords gives) and the next
  /// request_id in one FC16, then polls the result block until it answers (10 s at most).
  PlcAnswer request(cell::Command command, std::uint16_t job,
                    const std::vector<std::uint16_t>& robot_words);
  PlcAnswer request(cell::Command command, std::uint16_t job,
                    const geometry::Transform& base_T_flange) {
    return request(command, job, poseWords(base_T_flange));
  }

 private:
  std::unique_ptr<drivers::ModbusClient> client_;
  std::vector<std::uint16_t> status_;
  std::chrono::steady_clock::time_point status_time_;
  ValueFormat format_;
  std::optional<std::uint16_t> request_id_;  // the last one written; read from 214 at first use
};

struct ModbusSettings;

/// Fills the host and port that were not given from the configuration `file`'s `modbus:` (bind
/// 0.0.0.0, every interface, is reached on 127.0.0.1). Throws pickcell::InputError naming
/// modbus.port when it is 0 (any free port: only the daemon's log tells which) and no port was
/// given.
void useConfiguredEndpoint(SimPlcOptions& options, const ModbusSettings& modbus,
                           const std::string& file);

/// Connects (retrying for connect_timeout_ms, as a PLC does while the service starts), waits
/// until the cell has left booting (15 s at most) and prints the status line. Throws PlcLinkLost.
std::unique_ptr<PlcLink> connectToCell(const SimPlcOptions& options, std::ostream& out);

/// "%.*f".
std::string fixed(double value, int decimals);
/// "x 400.000 y 0.000 ..." with the format's field names.
std::string poseText(const std::vector<double>& values, const ValueFormat& format);
/// The flange pose robot_* / setpoint_* values stand for; nullopt when they are not a pose.
std::optional<geometry::Transform> poseOf(const std::vector<double>& values,
                                          const ValueFormat& format);

/// The pose every locate-and-pick request writes in robot_* (a home pose: the fixed camera does
/// not use it).
geometry::Transform homePose();

/// Runs `options.cycles` locate-and-pick requests for `job` and prints each answer, with the
/// truth (the nearest of `truth`; none when empty) beside each setpoint. Returns how many failed
/// or missed the truth; throws PlcLinkLost.
int runPickCycles(PlcLink& link, const SimPlcOptions& options, std::uint16_t job,
                  const std::vector<geometry::Transform>& truth, std::ostream& out);

/// The whole pick program: truth from options.config, connect, cycles, summary. Returns the
/// exit code; messages about failures go to `err`.
int runSimPlc(SimPlcOptions options, std::ostream& out, std::ostream& err);

}  // namespace pickcell::service
