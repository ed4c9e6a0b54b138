#include "cli/cli.hpp"

namespace pickcell::cli {

std::optional<std::string> ParsedArgs::value(const std::string& name) const {
  const auto it = values.find(name);
  if (it == values.end()) return std::nullopt;
  return it->second;
}

ParsedArgs parseArgs(const std::string& command, const std::vector<std::string>& args,
                     const std::set<std::string>& value_options,
                     const std::set<std::string>& flag_options) {
  ParsedArgs parsed;
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (options_done || a.size() < 2 || a[0] != '-') {
      parsed.positional.push_back(a);
      continue;
    }
    if (a == "--") {
      options_done = true;
      continue;
    }
    if (a == "-h" || a == "--help") {
      parsed.help = true;
      continue;
    }
    if (a.rfind("--", 0) != 0) throw UsageError(command, "unknown option '" + a + "'");
    std::string name = a.substr(2);
    std::optional<std::string> inline_value;
    if (const auto eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (value_options.count(name)) {
      if (parsed.values.count(name)) throw UsageError(command, "option --" + name + " given twice");
      if (inline_value) {
        parsed.values[name] = *inline_value;
      } else if (i + 1 < args.size()) {
        parsed.values[name] = args[++i];
      } else {
        throw UsageError(command, "option --" + name + " needs a value");
      }
    } else if (flag_options.count(name)) {
      if (inline_value) throw UsageError(command, "option --" + name + " takes no value");
      parsed.flags.insert(name);
    } else {
      throw UsageError(command, "unknown option '--" + name + "'");
    }
  }
  return parsed;
}

}  // namespace pickcell::cli
