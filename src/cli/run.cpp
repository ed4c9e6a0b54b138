#include <array>
#include <exception>

#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/records_command.hpp"
#include "cli/replay_command.hpp"
#include "cli/status_command.hpp"
#include "io/errors.hpp"

namespace pickcell::cli {
namespace {

struct Command {
  std::string_view name;
  const io::CommandSpec& (*spec)();
  int (*run)(const io::ParsedArgs&, const Console&);
};

constexpr std::array<Command, 9> kCommands = {{
    {"calibrate", calibrateSpec, runCalibrate},
    {"verify", verifySpec, runVerify},
    {"detect", detectSpec, runDetect},
    {"import-visp", importVispSpec, runImportVisp},
    {"plan", planSpec, runPlan},
    {"registers", registersSpec, runRegisters},
    {"records", recordsSpec, runRecords},
    {"replay", replaySpec, runReplay},
    {"status", statusSpec, runStatus},
}};

const Command* findCommand(const std::string& name) {
  for (const Command& c : kCommands) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

// `pickcell [--help | --version]`, `pickcell help [COMMAND]` and the unknown words.
int runTopLevel(const std::vector<std::string>& args, const Console& console,
                std::string_view version) {
  if (args.empty()) throw UsageError("pickcell", "no command given");
  if (args[0] == "help") {
    if (args.size() > 2) throw UsageError("pickcell", "help takes one COMMAND at most");
    const Command* command = args.size() == 2 ? findCommand(args[1]) : nullptr;
    if (args.size() == 2 && !command) {
      throw UsageError("pickcell", "unknown command '" + args[1] + "'");
    }
    console.out << io::helpText(command ? command->spec() : mainSpec());
    return kExitOk;
  }
  const ParsedArgs parsed = io::parseArgs(mainSpec(), args);
  if (io::answerHelpOrVersion(mainSpec(), parsed, version, console.out)) return kExitOk;
  throw UsageError("pickcell", parsed.positional.empty()
                                   ? "no command given"
                                   : "unknown command '" + parsed.positional[0] + "'");
}

int dispatch(const std::vector<std::string>& args, const Console& console,
             std::string_view version) {
  const Command* command = args.empty() ? nullptr : findCommand(args[0]);
  if (!command) return runTopLevel(args, console, version);
  const io::CommandSpec& spec = command->spec();
  const ParsedArgs parsed =
      io::parseArgs(spec, std::vector<std::string>(args.begin() + 1, args.end()));
  if (io::answerHelpOrVersion(spec, parsed, version, console.out)) return kExitOk;
  return command->run(parsed, console);
}

}  // namespace

int run(const std::vector<std::string>& args, const Console& console, std::string_view version) {
  try {
    return dispatch(args, console, version);
  } catch (const UsageError& e) {
    console.err << io::usageErrorText(e);
    return kExitBadInput;
  } catch (const InputError& e) {
    console.err << "pickcell: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    // Not expected: the solvers report a status. Still no result, and no file written.
    console.err << "pickcell: error: internal error: " << e.what() << "\n";
    return kExitNoResult;
  }
}

}  // namespace pickcell::cli
