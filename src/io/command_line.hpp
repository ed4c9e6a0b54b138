// The command lines of every pickcell program: which options a command takes, the parsing, and
// the --help and --version texts. The help is laid out the way help2man reads it (the man pages
// are generated from it): a "Usage:" line (alternatives on "  or:  " lines), a short description,
// "Options:" with each option at the start of a line indented by two spaces, then "Exit status:".
// --help, -h and --version are accepted by every command; a usage error names the option and
// points at the command's --help (exit code 2 in every program).
#pragma once

#include <map>
#include <optional>
#include <ostream>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace pickcell::io {

/// The exit code of a usage error, in every program.
constexpr int kExitUsage = 2;

/// A command line that does not fit the command's usage. `command` is the command as typed
/// ("pickcell calibrate", "pickcell-synth"): the message points at `command --help`.
class UsageError : public std::runtime_error {
 public:
  UsageError(std::string command, const std::string& reason)
      : std::runtime_error(reason), command_(std::move(command)) {}
  const std::string& command() const { return command_; }

 private:
  std::string command_;
};

/// One option: `--name` (a flag) or `--name VALUE` / `--name=VALUE`.
struct OptionSpec {
  std::string name;   ///< without the leading "--"
  std::string value;  ///< the placeholder of its value ("FILE"); empty for a flag
  std::string help;   ///< wrapped to the line width; "\n" starts a new line
};

/// A labelled entry of a list in the help: a subcommand, or an exit code and its meaning.
struct HelpEntry {
  std::string label;
  std::string help;
};

/// Everything a command's --help says, and the options its command line may hold.
struct CommandSpec {
  std::string command;                 ///< "pickcell calibrate"; its first word is the program
  std::vector<std::string> synopses;   ///< after the command: "DATASET [--out FILE]"
  std::string description;             ///< paragraphs as laid out (lines of at most 79 columns)
  std::vector<HelpEntry> commands;     ///< subcommands, listed under "Commands:"
  std::vector<OptionSpec> options;     ///< -h/--help and --version are added to these
  std::string notes;                   ///< after the options, as laid out
  std::vector<HelpEntry> exit_status;  ///< {"0", "success"}, ...
};

/// A parsed command line.
struct ParsedArgs {
  std::string command;  ///< CommandSpec::command, for the messages
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;  ///< --name VALUE or --name=VALUE
  std::set<std::string> flags;                ///< --name
  bool help = false;                          ///< -h or --help: the rest of the line was not read
  bool version = false;                       ///< --version: the rest of the line was not read

  bool flag(const std::string& name) const { return flags.count(name) > 0; }
  std::optional<std::string> value(const std::string& name) const;
  /// --name as a finite number in [min, max]; nullopt when not given. Throws UsageError
  /// "--name is 'TEXT', expected EXPECTED" for anything else.
  std::optional<double> number(const std::string& name, double min, double max,
                               const std::string& expected) const;
  /// --name as an integer in [min, max]; nullopt when not given. Throws UsageError
  /// "--name is 'TEXT', expected an integer MIN..MAX" for anything else.
  std::optional<long long> integer(const std::string& name, long long min, long long max) const;
};

/// Parses `args` (without the program name, and without the subcommand word) against `spec`.
/// "--" ends the options. -h/--help or --version stop the parsing (what follows is not read).
/// Throws UsageError for an unknown option, a missing value, a value given to a flag or an option
/// given twice.
ParsedArgs parseArgs(const CommandSpec& spec, const std::vector<std::string>& args);

/// A finite number (surrounding spaces and a leading '+' allowed), or nullopt.
std::optional<double> parseNumber(std::string_view text);

/// `text` as an integer in [min, max] (surrounding spaces and a leading '+' allowed). Throws
/// UsageError(command, "WHAT is 'TEXT', expected an integer MIN..MAX") for anything else; `what`
/// names the argument ("--count", "COUNT").
long long parseInteger(const std::string& command, const std::string& what, const std::string& text,
                       long long min, long long max);

/// The --help text of `spec`.
std::string helpText(const CommandSpec& spec);

/// The --version text: "<program> <version>\n", the program being the first word of the command.
std::string versionText(const CommandSpec& spec, std::string_view version);

/// Prints the help or the version to `out` when `parsed` asks for it; true if it did (the
/// program then exits 0).
bool answerHelpOrVersion(const CommandSpec& spec, const ParsedArgs& parsed,
                         std::string_view version, std::ostream& out);

/// "<program>: error: <reason>\n(see '<command> --help')\n".
std::string usageErrorText(const UsageError& error);

}  // namespace pickcell::io
