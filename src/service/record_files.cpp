#include "service/record_files.hpp"

#include <algorithm>
#include <fstream>
#include <optional>
#include <sstream>
#include <system_error>

#include "io/errors.hpp"
#include "io/output_directory.hpp"
#include "service/cycle_record_ring.hpp"

namespace pickcell::service {

namespace fs = std::filesystem;

fs::path recordsDirectory(const std::string& given) {
  std::error_code ec;
  const fs::path dir(given);
  if (fs::is_directory(dir / "records", ec)) return dir / "records";
  if (fs::is_directory(dir, ec)) return dir;
  throw InputError(given, 0, "",
                   io::whyNotADirectory(dir) +
                       ", expected a directory: pickcelld's state directory holding records/, or "
                       "a records directory");
}

std::vector<RecordFile> readRecordFiles(const fs::path& dir, std::vector<std::string>& skipped) {
  std::vector<RecordFile> records;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const auto id = recordJsonId(entry.path().filename().string());
    if (!id || !entry.is_regular_file(ec)) continue;
    std::ifstream in(entry.path(), std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    io::Document doc = io::Document::parse(text.str(), nullptr, false);
    if (!in || !doc.is_object()) {
      skipped.push_back(entry.path().string() + ": not a JSON record object");
      continue;
    }
    records.push_back({*id, std::move(doc)});
  }
  if (ec) throw InputError(dir.string(), 0, "", "cannot list the directory: " + ec.message());
  std::sort(records.begin(), records.end(),
            [](const RecordFile& a, const RecordFile& b) { return a.id < b.id; });
  return records;
}

std::string recordText(const io::Document& doc, const char* key, const std::string& fallback) {
  const auto it = doc.find(key);
  if (it == doc.end() || it->is_null()) return fallback;
  return it->is_string() ? it->get<std::string>() : io::json_write::scalarText(*it);
}

fs::path recordImage(const fs::path& dir, const io::Document& doc, const char* key) {
  const auto it = doc.find(key);
  std::error_code ec;
  if (it == doc.end() || !it->is_string()) return {};
  const std::string name = it->get<std::string>();
  // A record names a file beside it; anything else is not followed.
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") return {};
  const fs::path file = dir / name;
  return fs::is_regular_file(file, ec) ? file : fs::path();
}

}  // namespace pickcell::service
