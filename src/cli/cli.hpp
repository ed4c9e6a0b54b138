// Command-line parsing for the pickcell tool: positional arguments and --options, with usage
// errors (exit code 2) that say what was wrong and point at the command's --help.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace pickcell::cli {

/// Exit codes of the tool.
constexpr int kExitOk = 0;
constexpr int kExitNoResult = 1;  ///< calibration/verification could not produce a result
constexpr int kExitBadInput = 2;  ///< usage or input error

/// A command line that does not fit the command's usage.
class UsageError : public std::runtime_error {
 public:
  UsageError(std::string command, const std::string& reason)
      : std::runtime_error(reason), command_(std::move(command)) {}
  const std::string& command() const { return command_; }

 private:
  std::string command_;
};

struct ParsedArgs {
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;  ///< --name VALUE or --name=VALUE
  std::set<std::string> flags;                ///< --name
  bool help = false;

  bool flag(const std::string& name) const { return flags.count(name) > 0; }
  std::optional<std::string> value(const std::string& name) const;
};

/// Parses `args` (after the command word). `value_options` take a value, `flag_options` do not
/// (names without the leading "--"). "-h"/"--help" set `help`; "--" ends the options.
/// Throws UsageError for unknown options, a missing value or a repeated option.
ParsedArgs parseArgs(const std::string& command, const std::vector<std::string>& args,
                     const std::set<std::string>& value_options,
                     const std::set<std::string>& flag_options);

}  // namespace pickcell::cli
