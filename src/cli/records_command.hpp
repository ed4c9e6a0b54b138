// `pickcell records DIR [--failures] [--json]`: lists the cycle records pickcelld keeps under
// <state_directory>/records/ (README "Cycle records"), read straight from their JSON files.
#pragma once

#include "cli/commands.hpp"

namespace pickcell::cli {

const io::CommandSpec& recordsSpec();
int runRecords(const io::ParsedArgs& args, const Console& console);

}  // namespace pickcell::cli
