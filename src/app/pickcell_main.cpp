// The pickcell command-line tool; see 'pickcell --help'.
#include <unistd.h>

#include <iostream>
#include <string>
#include <vector>

#include "calibration/handeye.hpp"
#include "cli/commands.hpp"

int main(int argc, char** argv) {
  // Ceres (through glog) would otherwise log to stderr from the solvers and PnP: the commands
  // report their outcome themselves.
  pickcell::calibration::quietSolverLog();
  const std::vector<std::string> args(argv + 1, argv + argc);
  const pickcell::cli::Console console{std::cout, std::cerr, isatty(STDERR_FILENO) == 1};
  const int code = pickcell::cli::run(args, console, PICKCELL_VERSION);
  std::cout.flush();
  return code;
}
