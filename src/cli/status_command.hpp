// `pickcell status [--url URL] [--json]`: what a running pickcelld's status server reports
// (its /status.json, README "Status page and metrics"), printed for a terminal or as JSON.
#pragma once

#include "cli/commands.hpp"

namespace pickcell::cli {

const io::CommandSpec& statusSpec();
int runStatus(const io::ParsedArgs& args, const Console& console);

}  // namespace pickcell::cli
