// pickcelld's life: arguments, configuration, the cell service, and the wait for a stop signal.
// The program's main (src/app/pickcelld_main.cpp) only hands over its arguments.
//
// Signals are blocked in every thread and taken by sigwait() in the main thread, so shutdown work
// (finish the running cycle, close connections) runs as ordinary code, never in a handler.
#pragma once

#include <string>
#include <vector>

namespace pickcell::service {

/// Runs pickcelld with `args` (without the program name); returns the process exit code
/// (kDaemonExit* in daemon_config.hpp). Must be called from the main thread before any other
/// thread exists: it sets the signal mask every later thread inherits.
int runDaemon(const std::vector<std::string>& args, const std::string& version);

}  // namespace pickcell::service
