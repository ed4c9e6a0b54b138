#include <exception>

#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/registers_command.hpp"
#include "io/errors.hpp"

namespace pickcell::cli {

int run(const std::vector<std::string>& args, const Console& console) {
  if (args.empty()) {
    console.err << "pickcell: error: no command given\n\n" << mainUsage();
    return kExitBadInput;
  }
  const std::string& command = args[0];
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  try {
    if (command == "-h" || command == "--help" || command == "help") {
      console.out << mainUsage();
      return kExitOk;
    }
    if (command == "calibrate") return runCalibrate(rest, console);
    if (command == "verify") return runVerify(rest, console);
    if (command == "import-visp") return runImportVisp(rest, console);
    if (command == "plan") return runPlan(rest, console);
    if (command == "detect") return runDetect(rest, console);
    if (command == "registers") return runRegisters(rest, console);
    console.err << "pickcell: error: unknown command '" << command << "'\n\n" << mainUsage();
    return kExitBadInput;
  } catch (const UsageError& e) {
    console.err << "pickcell: error: " << e.what() << "\n(see 'pickcell " << e.command()
                << " --help')\n";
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
