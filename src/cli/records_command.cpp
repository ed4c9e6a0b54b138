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

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;

struct Record {
  std::uint64_t id = 0;
  io::Document doc;
};

// A state directory (with records/) or the records directory itself.
fs::path recordsDirectory(const std::string& given) {
  std::error_code ec;
  fs::path dir(given);
  if (fs::is_directory(dir / "records", ec)) return dir / "records";
  if (fs::is_directory(dir, ec)) return dir;
  throw InputError(given, 0, "",
                   "no such directory (expected a state directory holding records/, or a records "
                   "directory)");
}

// The id of a record file: 8 or more digits then ".json" (the images are 8 digits + ".png").
std::optional<std::uint64_t> recordId(const std::string& name) {
  constexpr std::string_view kSuffix = ".json";
  if (name.size() < 8 + kSuffix.size() || !name.ends_with(kSuffix)) return std::nullopt;
  const std::size_t digits = name.size() - kSuffix.size();
  std::uint64_t id = 0;
  const auto [end, ec] = std::from_chars(name.data(), name.data() + digits, id);
  if (ec != std::errc() || end != name.data() + digits) return std::nullopt;
  return id;
}

std::vector<Record> readRecords(const fs::path& dir, std::ostream& err) {
  std::vector<Record> records;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const auto id = recordId(name);
    if (!id || !entry.is_regular_file(ec)) continue;
    std::ifstream in(entry.path(), std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    io::Document doc = io::Document::parse(text.str(), nullptr, false);
    if (!in || !doc.is_object()) {
      // One damaged file must not hide the others.
      err << "pickcell records: skipping " << entry.path().string()
          << ": not a JSON record object\n";
      continue;
    }
    records.push_back({*id, std::move(doc)});
  }
  if (ec) throw InputError(dir.string(), 0, "", "cannot list the directory: " + ec.message());
  std::sort(records.begin(), records.end(),
            [](const Record& a, const Record& b) { return a.id < b.id; });
  return records;
}

std::string textOf(const io::Document& doc, const char* key, const std::string& fallback) {
  const auto it = doc.find(key);
  if (it == doc.end() || it->is_null()) return fallback;
  return it->is_string() ? it->get<std::string>() : io::json_write::scalarText(*it);
}

bool isFailure(const io::Document& doc) {
  return textOf(doc, "result", "") != "success";
}

// The image is there when the record names it and the file still exists.
bool hasImage(const fs::path& dir, const io::Document& doc) {
  const auto it = doc.find("image");
  std::error_code ec;
  return it != doc.end() && it->is_string() &&
         fs::is_regular_file(dir / it->get<std::string>(), ec);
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
                  static_cast<unsigned long long>(r->id), textOf(r->doc, "time", "?").c_str(),
                  textOf(r->doc, "result", "?").c_str(), textOf(r->doc, "job", "?").c_str(),
                  textOf(r->doc, "total_ms", "?").c_str(), hasImage(dir, r->doc) ? "yes" : "no");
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
  const fs::path dir = recordsDirectory(parsed.positional[0]);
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
