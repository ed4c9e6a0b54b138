#include "service/daemon.hpp"

#include <signal.h>

#include <csignal>
#include <cstring>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "camera/camera.hpp"
#include "io/command_line.hpp"
#include "io/errors.hpp"
#include "modbus/modbus_server.hpp"
#include "service/cell_service.hpp"
#include "service/daemon_config.hpp"
#include "service/logging.hpp"
#include "service/notify.hpp"

namespace pickcell::service {
namespace {

// The command line and --help (io/command_line.hpp lays it out, as for every program).
const io::CommandSpec& commandSpec() {
  static const io::CommandSpec spec{
      "pickcelld",
      {"--config FILE [--check]"},
      "The pick-cycle service of a vision-guided picking cell: grabs an image when the\n"
      "PLC requests it, locates the work target and answers the flange setpoint over\n"
      "Modbus/TCP.\n",
      {},
      {{"config", "FILE", "the configuration (YAML); see README.md, \"Configuration\""},
       {"check", "",
        "validate the configuration (and the files it names), print a summary, exit"}},
      "Signals: SIGTERM, SIGINT and SIGQUIT finish the running cycle, keep answering\n"
      "reads until its result was read (at most 2 s) and stop. SIGHUP re-reads the\n"
      "configuration and the calibration: a file that does not load is refused and the\n"
      "running one stays; one that loads is applied between two cycles (calibration,\n"
      "jobs, workspace, cycle.max_reprojection_rms_px, log.level; refused while a\n"
      "commissioning solve runs), and keys that need a restart (camera, modbus,\n"
      "commissioning, state_directory, cycle.grab_timeout_ms) are logged and keep\n"
      "their running value. SIGUSR1 logs a status line; SIGUSR2 is logged and ignored.\n",
      {{"0", "stopped by SIGTERM, SIGINT or SIGQUIT"},
       {"1", "runtime failure (camera or port not available)"},
       {"2", "usage or configuration error (the message names the file, line and key)"}}};
  return spec;
}

struct Args {
  std::string config;
  bool check = false;
};

// Parses the command line; nullopt with `exit_code` set when the run ends here (help, version,
// or a usage error already reported).
std::optional<Args> parseArgs(const std::vector<std::string>& argv, const std::string& version,
                              int* exit_code) {
  try {
    const io::ParsedArgs parsed = io::parseArgs(commandSpec(), argv);
    if (io::answerHelpOrVersion(commandSpec(), parsed, version, std::cout)) {
      *exit_code = kDaemonExitOk;
      return std::nullopt;
    }
    if (!parsed.positional.empty()) {
      throw io::UsageError(parsed.command, "unexpected argument '" + parsed.positional[0] + "'");
    }
    if (!parsed.value("config")) throw io::UsageError(parsed.command, "--config FILE is required");
    return Args{*parsed.value("config"), parsed.flag("check")};
  } catch (const io::UsageError& e) {
    // The journal reads the priority from the prefix; a terminal would show it as text.
    std::cerr << (stderrIsJournal() ? priorityPrefix(LogLevel::kError) : std::string())
              << io::usageErrorText(e);
    *exit_code = kDaemonExitConfig;
    return std::nullopt;
  }
}

// Every signal whose default action would end the daemon silently is taken by sigwait().
sigset_t blockStopSignals() {
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  for (const int signal_number : {SIGTERM, SIGINT, SIGQUIT, SIGHUP, SIGUSR1, SIGUSR2}) {
    sigaddset(&stop_signals, signal_number);
  }
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  // A PLC that drops its connection must not kill the service through a write.
  std::signal(SIGPIPE, SIG_IGN);
  return stop_signals;
}

int waitForStopSignal(const sigset_t& set) {
  for (;;) {
    int signal_number = 0;
    if (sigwait(&set, &signal_number) == 0) return signal_number;
  }
}

int fail(Logger& log, Notifier& notifier, const std::string& what, int exit_code) {
  log.error(what);
  notifier.status(exit_code == kDaemonExitConfig ? what : "failed: " + what);
  return exit_code;
}

void logConfiguration(Logger& log, const DaemonConfig& config) {
  log.info("configuration " + config.file.string() + ": camera " +
           std::string(camera::driverName(config.camera.driver)) + ", " +
           std::to_string(config.jobs.size()) + " job(s), calibration " +
           (config.calibration_file ? config.calibration_file->string() : std::string("none")));
}

bool isStopSignal(int signal_number) {
  return signal_number == SIGTERM || signal_number == SIGINT || signal_number == SIGQUIT;
}

// SIGHUP: the configuration on disk, read and checked here, is applied by the service between
// two cycles. SIGUSR1: status.
void onOtherSignal(int signal_number, const DaemonConfig& running, CellService& service,
                   Logger& log) {
  if (signal_number == SIGHUP) {
    try {
      DaemonConfig on_disk = loadDaemonConfig(running.file.string());
      log.notice("SIGHUP: configuration " + on_disk.file.string() +
                 " loads; applying it between cycles");
      service.reload(std::move(on_disk));
    } catch (const InputError& e) {
      log.error(std::string("SIGHUP: configuration on disk refused, the running one stays: ") +
                e.what());
    }
  } else if (signal_number == SIGUSR1) {
    log.notice("status: " + service.statusLine());
  } else {
    log.notice(std::string("received ") + strsignal(signal_number) + ", ignored");
  }
}

// Runs the service until SIGTERM/SIGINT/SIGQUIT. Throws what the service's start throws.
int serve(const DaemonConfig& config, const std::string& version, const sigset_t& stop_signals,
          Logger& log, Notifier& notifier) {
  CellService service(config, log, notifier);
  service.statusFeed().setVersion(version);
  service.start();
  // Camera open and port listening: now clients can connect and the unit may count as up.
  notifier.ready();
  log.notice("pickcelld ready, Modbus port " + std::to_string(service.port()));
  int signal_number = 0;
  while (!isStopSignal(signal_number = waitForStopSignal(stop_signals))) {
    onOtherSignal(signal_number, config, service, log);
  }
  log.notice(std::string("received ") + strsignal(signal_number) +
             ", finishing the running cycle and stopping");
  notifier.stopping();
  service.stop();
  log.notice("pickcelld stopped");
  return kDaemonExitOk;
}

}  // namespace

int runDaemon(const std::vector<std::string>& argv, const std::string& version) {
  // Before any thread exists, so every thread inherits the mask and only sigwait() sees them.
  const sigset_t stop_signals = blockStopSignals();
  int exit_code = kDaemonExitOk;
  const auto args = parseArgs(argv, version, &exit_code);
  if (!args) return exit_code;

  Logger log(std::cerr, LogLevel::kInfo, stderrLogOutput());
  Notifier notifier;
  DaemonConfig config;
  try {
    config = loadDaemonConfig(args->config);
  } catch (const InputError& e) {
    return fail(log, notifier, std::string("configuration error: ") + e.what(), kDaemonExitConfig);
  }
  log.setLevel(config.log_level);
  logConfiguration(log, config);
  if (args->check) {
    std::cout << "configuration OK: " << config.file.string() << "\n";
    return kDaemonExitOk;
  }
  try {
    return serve(config, version, stop_signals, log, notifier);
  } catch (const drivers::ModbusServerError& e) {
    // Usually the port is still held (another instance): a restart later may succeed.
    return fail(log, notifier, std::string("Modbus server: ") + e.what(), kDaemonExitFailure);
  } catch (const camera::CameraError& e) {
    return fail(log, notifier, std::string("camera not available: ") + e.what(),
                kDaemonExitFailure);
  } catch (const InputError& e) {
    return fail(log, notifier, std::string("configuration error: ") + e.what(), kDaemonExitConfig);
  } catch (const std::exception& e) {
    return fail(log, notifier, std::string("internal error: ") + e.what(), kDaemonExitFailure);
  }
}

}  // namespace pickcell::service
