#include "cli/registers_command.hpp"

#include "cli/cli.hpp"
#include "cell/register_map.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::cli {

std::string registersUsage() {
  return R"(usage: pickcell registers [--format csv|md] [--config FILE]

Prints the Modbus register map between the PLC and pickcelld (name, address, count, type, access,
unit, description) followed by the result codes, the command codes and the calibration
verdicts. Addresses are 0-based holding registers (4xxxx notation: add 40001).

options:
  --format F     csv (default) or md (a Markdown table)
  --config FILE  a pickcelld configuration: print the map with its modbus.value_encoding,
                 float_word_order and pose_convention (default: float32, ABCD, xyz_mm_rpy_deg)
)";
}

int runRegisters(const std::vector<std::string>& args, const Console& console) {
  const ParsedArgs parsed = parseArgs("registers", args, {"format", "config"}, {});
  if (parsed.help) {
    console.out << registersUsage();
    return kExitOk;
  }
  if (!parsed.positional.empty()) {
    throw UsageError("registers", "unexpected argument '" + parsed.positional[0] + "'");
  }
  const std::string format_name = parsed.value("format").value_or("csv");
  const auto format = cell::parseRegisterFormat(format_name);
  if (!format) {
    throw UsageError("registers", "--format is '" + format_name + "', expected csv or md");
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
