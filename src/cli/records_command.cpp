#include "cli/records_command.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <system_error>
#include <utility>

#include "cli/cli.hpp"
#include "io/errors.hpp"
#include "io/json_write.hpp"
#include "service/record_files.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;

using Record = service::RecordFile;
using service::recordText;

std::vector<Record> readRecords(const fs::path& dir, std::ostream& err) {
  std::vector<std::string> skipped;
  std::vector<Record> records = service::readRecordFiles(dir, skipped);
  for (const std::string& why : skipped) err << "pickcell records: skipping " << why << "\n";
  return records;
}

bool isFailure(const io::Document& doc) {
  return recordText(doc, "result", "") != "success";
}

std::string setpointText(const io::Document& doc) {
  const auto it = doc.find("setpoint");
  if (it == doc.end() || !it->is_object()) return "-";
  std::string text;
  for (const auto& [name, value] : it->items()) {
    char number[48];
    std::snprintf(number, sizeof number, "%.3f", value.is_number() ? value.get<double>() : 0.0);
    text += (text.empty() ? "" : " ") + name + "=" + (value.is_number() ? number : "?");
  }
  return text.empty() ? "-" : text;
}

void printTable(const fs::path& dir, const std::vector<const Record*>& records, std::ostream& out) {
  char line[512];
  std::snprintf(line, sizeof line, "%8s  %-24s  %-20s  %5s  %8s  %-5s  %s\n", "id", "time (UTC)",
                "result", "job", "total_ms", "image", "setpoint");
  out << line;
  for (const Record* r : records) {
    std::snprintf(line, sizeof line, "%8llu  %-24s  %-20s  %5s  %8s  %-5s  ",
                  static_cast<unsigned long long>(r->id), recordText(r->doc, "time", "?").c_str(),
                  recordText(r->doc, "result", "?").c_str(), recordText(r->doc, "job", "?").c_str(),
                  recordText(r->doc, "total_ms", "?").c_str(), !service::recordImage(dir, r->doc).empty() ? "yes" : "no");
    out << line << setpointText(r->doc) << "\n";
  }
}

}  // namespace

const io::CommandSpec& recordsSpec() {
  static const io::CommandSpec spec{
      "pickcell records",
      {"DIR [--failures] [--json]"},
      "Lists the cycle records pickcelld keeps, oldest first: one line per answered\n"
      "request with its id, time (UTC), result, job, cycle time (ms), whether its image\n"
      "is kept, and the setpoint it answered. DIR is pickcelld's state directory (its\n"
      "records/ is read) or a records directory.\n",
      {},
      {{"failures", "", "only the records whose result is not success"},
       {"json", "", "the records as a JSON array, each as stored in its ID.json file"}},
      {},
      {{"0", "listed (also when there are no records)"},
       {"2", "usage error, or DIR is no directory"}}};
  return spec;
}

int runRecords(const io::ParsedArgs& parsed, const Console& console) {
  if (parsed.positional.size() != 1) {
    throw UsageError(parsed.command,
                     parsed.positional.empty()
                         ? "expected DIR, the state directory (or a records directory)"
                         : "unexpected argument '" + parsed.positional[1] + "'");
  }
  const fs::path dir = service::recordsDirectory(parsed.positional[0]);
  const std::vector<Record> records = readRecords(dir, console.err);
  std::vector<const Record*> shown;
  for (const Record& r : records) {
    if (!parsed.flag("failures") || isFailure(r.doc)) shown.push_back(&r);
  }
  if (parsed.flag("json")) {
    io::Document array = io::Document::array();
    for (const Record* r : shown) array.push_back(r->doc);
    console.out << io::json_write::toJson(array);
    return kExitOk;
  }
  if (shown.empty()) {
    console.out << "no " << (parsed.flag("failures") ? "failed " : "") << "records in "
                << dir.string() << "\n";
    return kExitOk;
  }
  printTable(dir, shown, console.out);
  return kExitOk;
}

}  // namespace pickcell::cli
