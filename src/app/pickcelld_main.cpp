// pickcelld: the cell service. Reads one configuration file, opens the camera, serves the
// register map to the PLC over Modbus/TCP and runs pick cycles until SIGTERM or SIGINT.
//
// Signals are blocked in every thread and taken by sigwait() in the main thread, so shutdown
// work (finish the running cycle, close connections) runs as ordinary code, never in a handler.
#include <signal.h>
#include <unistd.h>

#include <csignal>
#include <cstring>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "service/cell_service.hpp"
#include "service/daemon_config.hpp"
#include "service/logging.hpp"
#include "service/notify.hpp"
#include "camera/camera.hpp"
#include "io/errors.hpp"
#include "modbus/modbus_server.hpp"

namespace {

using namespace pickcell::service;

constexpr const char* kUsage =
    R"(usage: pickcelld --config FILE [--check]

The pick-cycle service of a vision-guided picking cell: grabs an image when the PLC requests it,
locates the work target and answers the flange setpoint over Modbus/TCP.

options:
  --config FILE   the configuration (YAML); see README.md, "Configuration"
  --check         validate the configuration (and the files it names), print a summary, exit
  --version       print the version and exit
  -h, --help      this text

Exit codes: 0 stopped by SIGTERM/SIGINT, 1 runtime failure (camera or port not available),
2 usage or configuration error (the message names the file, line and key).
Signals: SIGTERM/SIGINT finish the running cycle and stop.
)";

struct Args {
  std::string config;
  bool check = false;
};

std::optional<Args> parse(const std::vector<std::string>& argv, int* exit_code) {
  Args args;
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      *exit_code = kDaemonExitOk;
      return std::nullopt;
    }
    if (a == "--version") {
      std::cout << "pickcelld " << PICKCELL_VERSION << "\n";
      *exit_code = kDaemonExitOk;
      return std::nullopt;
    }
    if (a == "--check") {
      args.check = true;
    } else if (a == "--config" && i + 1 < argv.size()) {
      args.config = argv[++i];
    } else if (a.rfind("--config=", 0) == 0) {
      args.config = a.substr(9);
    } else {
      std::cerr << priorityPrefix(LogLevel::kError) << "pickcelld: unknown or incomplete option '"
                << a << "'\n"
                << kUsage;
      *exit_code = kDaemonExitConfig;
      return std::nullopt;
    }
  }
  if (args.config.empty()) {
    std::cerr << priorityPrefix(LogLevel::kError) << "pickcelld: --config FILE is required\n"
              << kUsage;
    *exit_code = kDaemonExitConfig;
    return std::nullopt;
  }
  return args;
}

int waitForStopSignal(const sigset_t& set) {
  for (;;) {
    int signal_number = 0;
    if (sigwait(&set, &signal_number) == 0) return signal_number;
  }
}

}  // namespace

int main(int argc, char** argv) {
  // Before any thread exists, so every thread inherits the mask and only sigwait() sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  // A PLC that drops its connection must not kill the service through a write.
  std::signal(SIGPIPE, SIG_IGN);

  int exit_code = kDaemonExitOk;
  const auto args = parse(std::vector<std::string>(argv + 1, argv + argc), &exit_code);
  if (!args) return exit_code;

  Logger log(std::cerr);
  Notifier notifier;
  DaemonConfig config;
  try {
    config = loadDaemonConfig(args->config);
  } catch (const pickcell::InputError& e) {
    log.error(std::string("configuration error: ") + e.what());
    notifier.status(std::string("configuration error: ") + e.what());
    return kDaemonExitConfig;
  }
  log.setLevel(config.log_level);
  log.info("configuration " + config.file.string() + ": camera " +
           std::string(pickcell::camera::driverName(config.camera.driver)) + ", " +
           std::to_string(config.jobs.size()) + " job(s), calibration " +
           (config.calibration_file ? config.calibration_file->string() : std::string("none")));
  if (args->check) {
    std::cout << "configuration OK: " << config.file.string() << "\n";
    return kDaemonExitOk;
  }

  try {
    CellService service(config, log, notifier);
    service.start();
    // Camera open and port listening: now clients can connect and the unit may count as up.
    notifier.ready();
    log.notice("pickcelld ready, Modbus port " + std::to_string(service.port()));
    const int signal_number = waitForStopSignal(stop_signals);
    log.notice(std::string("received ") + strsignal(signal_number) +
               ", finishing the running cycle and stopping");
    notifier.stopping();
    service.stop();
    log.notice("pickcelld stopped");
    return kDaemonExitOk;
  } catch (const pickcell::drivers::ModbusServerError& e) {
    // Usually the port is still held (another instance): a restart later may succeed.
    log.error(std::string("Modbus server: ") + e.what());
    notifier.status(std::string("failed: ") + e.what());
    return kDaemonExitFailure;
  } catch (const pickcell::camera::CameraError& e) {
    log.error(std::string("camera not available: ") + e.what());
    notifier.status(std::string("failed: ") + e.what());
    return kDaemonExitFailure;
  } catch (const pickcell::InputError& e) {
    log.error(std::string("configuration error: ") + e.what());
    notifier.status(std::string("configuration error: ") + e.what());
    return kDaemonExitConfig;
  } catch (const std::exception& e) {
    log.error(std::string("internal error: ") + e.what());
    notifier.status(std::string("failed: ") + e.what());
    return kDaemonExitFailure;
  }
}
