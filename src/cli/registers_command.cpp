// `pickcell registers`: prints the Modbus register map and the result codes, for the PLC
// programmer, as configured for a cell (encoding, word order, pose convention) or with defaults.
#include "cell/register_map.hpp"
#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::cli {

int runRegisters(const ParsedArgs& parsed, const Console& console) {
  if (!parsed.positional.empty()) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[0] + "'");
  }
  const std::string format_name = parsed.value("format").value_or("csv");
  const auto format = cell::parseRegisterFormat(format_name);
  if (!format) {
    throw UsageError(parsed.command, "--format is '" + format_name + "', expected csv or md");
  }
  cell::RegisterMapOptions options;
  if (const auto config_file = parsed.value("config")) {
    // Only the `modbus:` keys shape the map; pickcelld --check validates the whole file.
    const YAML::Node root =
        io::yaml_read::loadFile(*config_file, "the pickcelld configuration (YAML)");
    const io::yaml_read::MapReader config(root, *config_file, "");
    if (config.has("modbus")) options = cell::parseRegisterMapOptions(config.map("modbus"));
  }
  cell::writeRegisterMap(console.out, *format, options);
  console.out << "\n";
  cell::writeResultCodes(console.out, *format);
  console.out << "\n";
  cell::writeCommandCodes(console.out, *format);
  console.out << "\n";
  cell::writeVerdictCodes(console.out, *format);
  return kExitOk;
}

}  // namespace pickcell::cli
