// pickcell-sim-plc: a simulated PLC for pickcelld (src/service/sim_plc.hpp, the pick cycles, and
// src/service/sim_commissioning.hpp, --commission). This file only reads the options.
//
// Exit codes: 0 every step succeeded (and, with truth, within the limits), 1 a step failed or
// missed the truth, 2 usage or configuration error, 3 cannot talk to the service.
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include "io/command_line.hpp"
#include "service/sim_commissioning.hpp"
#include "service/sim_plc.hpp"

namespace {

using pickcell::io::CommandSpec;
using pickcell::io::ParsedArgs;
using pickcell::io::UsageError;
using pickcell::service::SimPlcOptions;

const CommandSpec& spec() {
  static const CommandSpec spec{
      "pickcell-sim-plc",
      {"[--config FILE] [OPTION]...", "--commission --config FILE [OPTION]..."},
      "A simulated PLC for pickcelld: waits for state ready, then runs N locate-and-pick\n"
      "requests (command 1, job J) and prints each result. With --config FILE (the\n"
      "daemon's configuration) it connects to the configuration's modbus.bind and\n"
      "modbus.port and, for a simulated cell, prints each setpoint beside the scene's\n"
      "truth.\n"
      "\n"
      "With --commission it plays the robot program of a commissioning on the simulated\n"
      "cell (its camera.sim.flange_target is the board on the robot's flange), one line\n"
      "per step: clear_samples; N captures at the poses the daemon suggests\n"
      "(next_pose_*); solve, printing the verdict and calib_*; accept (only an ok\n"
      "verdict; otherwise it stops with the advice); check_pose at 3 of the captured\n"
      "poses; teach_grasp of job J at its true grasp; --cycles picks against the truth;\n"
      "and the accepted calibration (<state_directory>/calibration.yaml) beside the\n"
      "simulated truth (camera.sim.base_T_camera).\n",
      {},
      {{"host", "H", "service address (default: modbus.bind of --config, else 127.0.0.1)"},
       {"port", "P", "Modbus/TCP port (default: modbus.port of --config, else 1502)"},
       {"config", "FILE", "pickcelld configuration: the address, and the truth of a sim cell"},
       {"cycles", "N", "locate-and-pick requests to run (default 5)"},
       {"job", "J", "value written to `job` (default: the first job of --config, else 1)"},
       {"interval-ms", "T", "pause between pick requests (default 0)"},
       {"connect-timeout-ms", "T", "keep retrying the connection this long (default 15000)"},
       {"max-error-mm", "E", "with truth: a setpoint further than E mm is a failure (default 0.5)"},
       {"max-error-deg", "A",
        "with truth: a rotation error beyond A deg is a failure (default 0.05)"},
       {"commission", "", "run the commissioning program (needs --config)"},
       {"captures", "N",
        "samples to record (default: the configuration's commissioning.plan.count)"},
       {"max-calibration-error-mm", "E", "accepted base_T_camera against the truth (default 0.2)"},
       {"max-calibration-error-deg", "A", "the same for its rotation (default 0.02)"},
       {"solve-timeout-s", "S", "wait this long for the solve (default 120)"}},
      {},
      {{"0", "every step succeeded (and, with truth, within the limits)"},
       {"1", "a step failed or missed the truth"},
       {"2", "usage or configuration error"},
       {"3", "the service cannot be reached or stopped answering"}}};
  return spec;
}

int integerOf(const ParsedArgs& parsed, const std::string& name, int fallback, int min, int max) {
  return static_cast<int>(parsed.integer(name, min, max).value_or(fallback));
}

SimPlcOptions optionsOf(const ParsedArgs& parsed) {
  constexpr double kAny = std::numeric_limits<double>::max();
  constexpr int kMaxInt = std::numeric_limits<int>::max();
  if (!parsed.positional.empty()) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[0] + "'");
  }
  SimPlcOptions o;
  o.host = parsed.value("host");
  if (const auto port = parsed.integer("port", 1, 65535)) o.port = static_cast<int>(*port);
  o.config = parsed.value("config").value_or("");
  o.cycles = integerOf(parsed, "cycles", o.cycles, 0, kMaxInt);
  if (const auto job = parsed.integer("job", 0, 65535)) o.job = static_cast<int>(*job);
  o.interval_ms = integerOf(parsed, "interval-ms", o.interval_ms, 0, kMaxInt);
  o.connect_timeout_ms = integerOf(parsed, "connect-timeout-ms", o.connect_timeout_ms, 0, kMaxInt);
  o.max_error_mm = parsed.number("max-error-mm", 0, kAny, "mm >= 0").value_or(o.max_error_mm);
  o.max_error_deg = parsed.number("max-error-deg", 0, kAny, "deg >= 0").value_or(o.max_error_deg);
  o.commission = parsed.flag("commission");
  if (const auto n = parsed.integer("captures", 1, 65535)) o.captures = static_cast<int>(*n);
  o.max_calibration_error_mm = parsed.number("max-calibration-error-mm", 0, kAny, "mm >= 0")
                                   .value_or(o.max_calibration_error_mm);
  o.max_calibration_error_deg = parsed.number("max-calibration-error-deg", 0, kAny, "deg >= 0")
                                    .value_or(o.max_calibration_error_deg);
  o.solve_timeout_s = integerOf(parsed, "solve-timeout-s", o.solve_timeout_s, 1, 86400);
  if (o.commission && o.config.empty()) {
    throw UsageError(parsed.command,
                     "--commission needs --config FILE (the daemon's configuration of the "
                     "simulated cell)");
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  SimPlcOptions options;
  try {
    const ParsedArgs parsed =
        pickcell::io::parseArgs(spec(), std::vector<std::string>(argv + 1, argv + argc));
    if (pickcell::io::answerHelpOrVersion(spec(), parsed, PICKCELL_VERSION, std::cout)) return 0;
    options = optionsOf(parsed);
  } catch (const UsageError& e) {
    std::cerr << pickcell::io::usageErrorText(e);
    return pickcell::service::kSimPlcExitUsage;
  }
  if (options.commission) {
    return pickcell::service::runSimCommissioning(options, std::cout, std::cerr);
  }
  return pickcell::service::runSimPlc(options, std::cout, std::cerr);
}
