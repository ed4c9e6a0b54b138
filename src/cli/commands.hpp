// The pickcell command-line tool's commands. Each returns the process exit code (cli.hpp) and
// writes results to `out` and messages to `err`; setup problems propagate as pickcell::InputError
// or cli::UsageError, which run() turns into exit code 2.
#pragma once

#include <ostream>
#include <string>
#include <vector>

namespace pickcell::cli {

/// Where messages go and whether `err` is a terminal (progress lines only then).
struct Console {
  std::ostream& out;
  std::ostream& err;
  bool err_is_terminal = false;
};

int runCalibrate(const std::vector<std::string>& args, const Console& console);
int runVerify(const std::vector<std::string>& args, const Console& console);
int runImportVisp(const std::vector<std::string>& args, const Console& console);
int runPlan(const std::vector<std::string>& args, const Console& console);
int runDetect(const std::vector<std::string>& args, const Console& console);

/// The whole tool: `args` without the program name. Never throws.
int run(const std::vector<std::string>& args, const Console& console);

/// Usage texts.
std::string mainUsage();
std::string calibrateUsage();
std::string verifyUsage();
std::string importVispUsage();
std::string planUsage();
std::string detectUsage();

}  // namespace pickcell::cli
