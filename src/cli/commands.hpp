// The pickcell command-line tool's commands. run() parses a command's line against its spec
// (usage.cpp) and answers --help and --version; each runX() gets the parsed line, returns the
// process exit code (cli.hpp) and writes results to `out` and messages to `err`. Setup problems
// propagate as pickcell::InputError or io::UsageError, which run() turns into exit code 2.
#pragma once

#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "io/command_line.hpp"

namespace pickcell::cli {

/// Where messages go, whether `err` is a terminal (progress lines only then) and whether notes
/// are wanted (`quiet`: warnings and errors only).
struct Console {
  std::ostream& out;
  std::ostream& err;
  bool err_is_terminal = false;
  bool quiet = false;
};

int runCalibrate(const io::ParsedArgs& args, const Console& console);
int runVerify(const io::ParsedArgs& args, const Console& console);
int runImportVisp(const io::ParsedArgs& args, const Console& console);
int runPlan(const io::ParsedArgs& args, const Console& console);
int runDetect(const io::ParsedArgs& args, const Console& console);
int runRegisters(const io::ParsedArgs& args, const Console& console);

/// The whole tool: `args` without the program name; `version` for --version. Never throws.
int run(const std::vector<std::string>& args, const Console& console, std::string_view version);

/// The command lines and --help texts.
const io::CommandSpec& mainSpec();
const io::CommandSpec& calibrateSpec();
const io::CommandSpec& verifySpec();
const io::CommandSpec& detectSpec();
const io::CommandSpec& importVispSpec();
const io::CommandSpec& planSpec();
const io::CommandSpec& registersSpec();

}  // namespace pickcell::cli
