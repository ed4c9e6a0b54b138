// `pickcell replay --config FILE [DIR]`: runs the images of the cycle records again through the
// configuration as it is now (README "Cycle records"), to see what a new calibration or
// configuration would have answered.
#pragma once

#include "cli/commands.hpp"

namespace pickcell::cli {

const io::CommandSpec& replaySpec();
int runReplay(const io::ParsedArgs& args, const Console& console);

}  // namespace pickcell::cli
