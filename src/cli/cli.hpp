// Exit codes of the pickcell tool; its command lines are parsed by io/command_line.hpp, as every
// program's are (usage errors: exit code 2, naming the option, pointing at the command's --help).
#pragma once

#include "io/command_line.hpp"

namespace pickcell::cli {

/// Exit codes of the tool.
constexpr int kExitOk = 0;
constexpr int kExitNoResult = 1;  ///< calibration/verification could not produce a result
constexpr int kExitBadInput = io::kExitUsage;  ///< usage or input error

using io::ParsedArgs;
using io::UsageError;

}  // namespace pickcell::cli
