// `pickcell registers`: prints the Modbus register map and the result codes, for the PLC
// programmer, as configured for a cell (encoding, word order, pose convention) or with defaults.
#pragma once

#include <string>
#include <vector>

#include "cli/commands.hpp"

namespace pickcell::cli {

int runRegisters(const std::vector<std::string>& args, const Console& console);
std::string registersUsage();

}  // namespace pickcell::cli
