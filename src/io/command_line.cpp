#include "io/command_line.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

namespace pickcell::io {
namespace {

constexpr std::size_t kLineWidth = 79;
// A label longer than this gets its help on the next line.
constexpr std::size_t kMaxInlineLabel = 24;
// help2man takes a help on the line after its label only when it is indented this far.
constexpr std::size_t kMinNextLineIndent = 20;

std::string_view trimmed(std::string_view text) {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  while (!text.empty() && text.back() == ' ') text.remove_suffix(1);
  return text;
}

// Greedy word wrap of each "\n"-separated line of `text` to `width` columns.
std::vector<std::string> wrapped(const std::string& text, std::size_t width) {
  std::vector<std::string> lines;
  std::istringstream paragraphs(text);
  for (std::string paragraph; std::getline(paragraphs, paragraph);) {
    std::istringstream words(paragraph);
    std::string line;
    for (std::string word; words >> word;) {
      if (!line.empty() && line.size() + 1 + word.size() > width) {
        lines.push_back(line);
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
    }
    lines.push_back(line);
  }
  return lines;
}

// "  LABEL  help..." with every help starting in one column and continued there.
std::string entryList(const std::vector<HelpEntry>& entries) {
  std::size_t label_width = 0;
  bool overflow = false;
  for (const HelpEntry& e : entries) {
    if (e.label.size() <= kMaxInlineLabel) {
      label_width = std::max(label_width, e.label.size());
    } else {
      overflow = true;
    }
  }
  std::size_t column = 2 + label_width + 2;
  if (overflow) column = std::max(column, kMinNextLineIndent);
  const std::size_t help_width = std::max<std::size_t>(kLineWidth - column, 30);
  const std::string indent(column, ' ');
  std::string out;
  for (const HelpEntry& e : entries) {
    std::string line = "  " + e.label;
    const std::vector<std::string> help = wrapped(e.help, help_width);
    for (std::size_t i = 0; i < help.size(); ++i) {
      if (i == 0 && line.size() + 2 <= column) {
        line.resize(column, ' ');
        out += line + help[i] + "\n";
      } else {
        if (i == 0) out += line + "\n";
        out += indent + help[i] + "\n";
      }
    }
    if (help.empty()) out += line + "\n";
  }
  return out;
}

std::vector<HelpEntry> optionEntries(const CommandSpec& spec) {
  std::vector<HelpEntry> entries;
  for (const OptionSpec& o : spec.options) {
    entries.push_back({"--" + o.name + (o.value.empty() ? "" : " " + o.value), o.help});
  }
  entries.push_back({"-h, --help", "print this help and exit"});
  entries.push_back({"--version", "print the version and exit"});
  return entries;
}

std::string withNewline(const std::string& text) {
  return text.empty() || text.back() == '\n' ? text : text + "\n";
}

std::string programOf(const std::string& command) {
  return command.substr(0, command.find(' '));
}

}  // namespace

std::optional<std::string> ParsedArgs::value(const std::string& name) const {
  const auto it = values.find(name);
  if (it == values.end()) return std::nullopt;
  return it->second;
}

std::optional<double> ParsedArgs::number(const std::string& name, double min, double max,
                                         const std::string& expected) const {
  const auto text = value(name);
  if (!text) return std::nullopt;
  const auto number = parseNumber(*text);
  if (!number || *number < min || *number > max) {
    throw UsageError(command, "--" + name + " is '" + *text + "', expected " + expected);
  }
  return number;
}

std::optional<long long> ParsedArgs::integer(const std::string& name, long long min,
                                             long long max) const {
  const auto text = value(name);
  if (!text) return std::nullopt;
  return parseInteger(command, "--" + name, *text, min, max);
}

long long parseInteger(const std::string& command, const std::string& what, const std::string& text,
                       long long min, long long max) {
  std::string_view digits = trimmed(text);
  if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);
  long long number = 0;
  const auto result = std::from_chars(digits.data(), digits.data() + digits.size(), number);
  if (digits.empty() || result.ec != std::errc() || result.ptr != digits.data() + digits.size() ||
      number < min || number > max) {
    throw UsageError(command, what + " is '" + text + "', expected an integer " +
                                  std::to_string(min) + ".." + std::to_string(max));
  }
  return number;
}

std::optional<double> parseNumber(std::string_view text) {
  text = trimmed(text);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);  // from_chars takes no '+'
  double value = 0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || result.ec != std::errc() || result.ptr != text.data() + text.size() ||
      !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

ParsedArgs parseArgs(const CommandSpec& spec, const std::vector<std::string>& args) {
  std::map<std::string, const OptionSpec*> known;
  for (const OptionSpec& o : spec.options) known[o.name] = &o;
  ParsedArgs parsed;
  parsed.command = spec.command;
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (options_done || a.size() < 2 || a[0] != '-') {
      parsed.positional.push_back(a);
    } else if (a == "--") {
      options_done = true;
    } else if (a == "-h" || a == "--help") {
      parsed.help = true;
      return parsed;
    } else if (a == "--version") {
      parsed.version = true;
      return parsed;
    } else if (a.rfind("--", 0) != 0) {
      throw UsageError(spec.command, "unknown option '" + a + "'");
    } else {
      const std::size_t eq = a.find('=');
      const std::string name = a.substr(2, eq == std::string::npos ? std::string::npos : eq - 2);
      const auto option = known.find(name);
      if (option == known.end()) throw UsageError(spec.command, "unknown option '--" + name + "'");
      const bool takes_value = !option->second->value.empty();
      if (parsed.flag(name) || parsed.values.count(name)) {
        throw UsageError(spec.command, "option --" + name + " given twice");
      }
      if (!takes_value) {
        if (eq != std::string::npos) {
          throw UsageError(spec.command, "option --" + name + " takes no value");
        }
        parsed.flags.insert(name);
      } else if (eq != std::string::npos) {
        parsed.values[name] = a.substr(eq + 1);
      } else if (i + 1 < args.size()) {
        parsed.values[name] = args[++i];
      } else {
        throw UsageError(spec.command,
                         "option --" + name + " needs a value (" + option->second->value + ")");
      }
    }
  }
  return parsed;
}

std::string helpText(const CommandSpec& spec) {
  std::string out;
  if (spec.synopses.empty()) out += "Usage: " + spec.command + "\n";
  for (std::size_t i = 0; i < spec.synopses.size(); ++i) {
    out += (i == 0 ? "Usage: " : "  or:  ") + spec.command + " " + spec.synopses[i] + "\n";
  }
  out += withNewline(spec.description);
  if (!spec.commands.empty()) out += "\nCommands:\n" + entryList(spec.commands);
  out += "\nOptions:\n" + entryList(optionEntries(spec));
  if (!spec.notes.empty()) out += "\n" + withNewline(spec.notes);
  if (!spec.exit_status.empty()) out += "\nExit status:\n" + entryList(spec.exit_status);
  return out;
}

std::string versionText(const CommandSpec& spec, std::string_view version) {
  return programOf(spec.command) + " " + std::string(version) + "\n";
}

bool answerHelpOrVersion(const CommandSpec& spec, const ParsedArgs& parsed,
                         std::string_view version, std::ostream& out) {
  if (parsed.help) {
    out << helpText(spec);
  } else if (parsed.version) {
    out << versionText(spec, version);
  }
  return parsed.help || parsed.version;
}

std::string usageErrorText(const UsageError& error) {
  return programOf(error.command()) + ": error: " + error.what() + "\n(see '" + error.command() +
         " --help')\n";
}

}  // namespace pickcell::io
