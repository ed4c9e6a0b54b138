// pickcell-sim-plc: a simulated PLC for pickcelld (src/service/sim_plc.hpp, the pick cycles, and
// src/service/sim_commissioning.hpp, --commission). This file only reads the options.
//
// Exit codes: 0 every step succeeded (and, with truth, within the limits), 1 a step failed or
// missed the truth, 2 usage or configuration error, 3 cannot talk to the service.
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>

#include "service/sim_commissioning.hpp"
#include "service/sim_plc.hpp"

namespace {

using pickcell::service::SimPlcOptions;

constexpr const char* kUsage =
    R"(usage: pickcell-sim-plc [--host H] [--port P] [--cycles N] [--job J] [--config FILE]
                         [--interval-ms T] [--max-error-mm E] [--max-error-deg A]
       pickcell-sim-plc --commission --config FILE [--captures N] [--host H] [--port P]
                         [--cycles N] [--job J] [--max-calibration-error-mm E]
                         [--max-calibration-error-deg A] [--solve-timeout-s S]

A simulated PLC for pickcelld: waits for state ready, then runs N locate-and-pick requests
(command 1, job J) and prints each result. With --config FILE (the daemon's configuration of a
simulated cell) each setpoint is printed beside the scene's truth.

With --commission it plays the robot program of a commissioning on the simulated cell (its
camera.sim.flange_target is the board on the robot's flange), one line per step: clear_samples;
N captures at the poses the daemon suggests (next_pose_*); solve, printing the verdict and
calib_*; accept (only an ok verdict; otherwise it stops with the advice); check_pose at 3 of the
captured poses; teach_grasp of job J at its true grasp; --cycles picks against the truth; and
the accepted calibration (<state_directory>/calibration.yaml) beside the simulated truth
(camera.sim.base_T_camera). Exit 0 only when every step succeeded and the accepted base_T_camera
is within the calibration limits.

options:
  --host H          service address (default 127.0.0.1)
  --port P          Modbus/TCP port (default 1502)
  --cycles N        locate-and-pick requests to run (default 5)
  --job J           value written to `job` (default: the first job of --config, else 1)
  --config FILE     pickcelld configuration: truth of a sim camera cell
  --interval-ms T   pause between pick requests (default 0)
  --connect-timeout-ms T  keep retrying the connection this long (default 15000)
  --max-error-mm E  with truth: a setpoint further than E mm is a failure (default 0.5)
  --max-error-deg A with truth: a rotation error beyond A deg is a failure (default 0.05)
  --commission      run the commissioning program (needs --config)
  --captures N      samples to record (default: the configuration's commissioning.plan.count)
  --max-calibration-error-mm E   accepted base_T_camera against the truth (default 0.2)
  --max-calibration-error-deg A  (default 0.02)
  --solve-timeout-s S  wait this long for the solve (default 120)

exit codes: 0 good, 1 a step failed or missed the truth, 2 usage or configuration error,
3 the service cannot be reached or stopped answering.
)";

using Setter = void (*)(SimPlcOptions&, const std::string&);

// The options that take a value; std::stoi/stod throw for a value that is not a number.
const std::map<std::string, Setter>& valueOptions() {
  static const std::map<std::string, Setter> options = {
      {"--host", [](SimPlcOptions& o, const std::string& v) { o.host = v; }},
      {"--port", [](SimPlcOptions& o, const std::string& v) { o.port = std::stoi(v); }},
      {"--cycles", [](SimPlcOptions& o, const std::string& v) { o.cycles = std::stoi(v); }},
      {"--job", [](SimPlcOptions& o, const std::string& v) { o.job = std::stoi(v); }},
      {"--config", [](SimPlcOptions& o, const std::string& v) { o.config = v; }},
      {"--interval-ms",
       [](SimPlcOptions& o, const std::string& v) { o.interval_ms = std::stoi(v); }},
      {"--connect-timeout-ms",
       [](SimPlcOptions& o, const std::string& v) { o.connect_timeout_ms = std::stoi(v); }},
      {"--max-error-mm",
       [](SimPlcOptions& o, const std::string& v) { o.max_error_mm = std::stod(v); }},
      {"--max-error-deg",
       [](SimPlcOptions& o, const std::string& v) { o.max_error_deg = std::stod(v); }},
      {"--captures", [](SimPlcOptions& o, const std::string& v) { o.captures = std::stoi(v); }},
      {"--max-calibration-error-mm",
       [](SimPlcOptions& o, const std::string& v) { o.max_calibration_error_mm = std::stod(v); }},
      {"--max-calibration-error-deg",
       [](SimPlcOptions& o, const std::string& v) { o.max_calibration_error_deg = std::stod(v); }},
      {"--solve-timeout-s",
       [](SimPlcOptions& o, const std::string& v) { o.solve_timeout_s = std::stoi(v); }},
  };
  return options;
}

bool validOptions(const SimPlcOptions& o) {
  if (o.port < 1 || o.port > 65535 || o.cycles < 0 || (o.job && (*o.job < 0 || *o.job > 65535))) {
    std::cerr << "pickcell-sim-plc: --port 1..65535, --cycles >= 0, --job 0..65535\n";
    return false;
  }
  if ((o.captures && *o.captures < 1) || o.solve_timeout_s < 1) {
    std::cerr << "pickcell-sim-plc: --captures >= 1, --solve-timeout-s >= 1\n";
    return false;
  }
  return true;
}

bool parseOptions(int argc, char** argv, SimPlcOptions* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (a == "--commission") {
      o->commission = true;
      continue;
    }
    const auto option = valueOptions().find(a);
    if (option != valueOptions().end() && i + 1 < argc) {
      try {
        option->second(*o, argv[++i]);
      } catch (const std::exception&) {
        std::cerr << "pickcell-sim-plc: option " << a << " needs a number\n";
        return false;
      }
      continue;
    }
    std::cerr << "pickcell-sim-plc: unknown or incomplete option '" << a << "'\n" << kUsage;
    return false;
  }
  return validOptions(*o);
}

}  // namespace

int main(int argc, char** argv) {
  SimPlcOptions options;
  if (!parseOptions(argc, argv, &options)) return pickcell::service::kSimPlcExitUsage;
  if (options.commission) {
    return pickcell::service::runSimCommissioning(options, std::cout, std::cerr);
  }
  return pickcell::service::runSimPlc(options, std::cout, std::cerr);
}
