#include "service/http_files.hpp"

#include <algorithm>
#include <fstream>
#include <system_error>
#include <utility>

namespace pickcell::service::http_files {
namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxNameLength = 128;
constexpr int kMaxComponents = 4;

bool isAlnum(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}

std::string_view extensionOf(std::string_view name) {
  const auto dot = name.rfind('.');
  const auto slash = name.rfind('/');
  if (dot == std::string_view::npos || (slash != std::string_view::npos && dot < slash)) return {};
  return name.substr(dot + 1);
}

// Whether `path` (resolved) is `root` (resolved) or below it, compared component by component.
bool inside(const fs::path& root, const fs::path& path) {
  const auto [root_end, ignored] =
      std::mismatch(root.begin(), root.end(), path.begin(), path.end());
  static_cast<void>(ignored);
  return root_end == root.end();
}

}  // namespace

bool safeName(std::string_view name) {
  if (name.empty() || name.size() > kMaxNameLength || !isAlnum(name.front())) return false;
  return std::all_of(name.begin(), name.end(),
                     [](char c) { return isAlnum(c) || c == '.' || c == '_' || c == '-'; });
}

bool safeRelativePath(std::string_view path) {
  int components = 0;
  std::size_t start = 0;
  while (true) {
    const std::size_t slash = path.find('/', start);
    const std::string_view part = path.substr(
        start, slash == std::string_view::npos ? std::string_view::npos : slash - start);
    if (!safeName(part) || ++components > kMaxComponents) return false;
    if (slash == std::string_view::npos) return true;
    start = slash + 1;
  }
}

std::string contentTypeFor(std::string_view name) {
  static constexpr std::pair<std::string_view, std::string_view> kTypes[] = {
      {"html", "text/html; charset=utf-8"},
      {"svg", "image/svg+xml"},
      {"png", "image/png"},
      {"jpg", "image/jpeg"},
      {"css", "text/css; charset=utf-8"},
      {"js", "text/javascript; charset=utf-8"},
      {"json", "application/json"},
      {"txt", "text/plain; charset=utf-8"},
      {"csv", "text/csv; charset=utf-8"}};
  const std::string_view extension = extensionOf(name);
  for (const auto& [ext, type] : kTypes) {
    if (ext == extension) return std::string(type);
  }
  return {};
}

ServedFile readServedFile(const fs::path& root, std::string_view relative, std::size_t max_bytes) {
  ServedFile out;
  if (root.empty() || !safeRelativePath(relative)) return out;
  const std::string type = contentTypeFor(relative);
  if (type.empty()) return out;
  std::error_code ec;
  const fs::path real_root = fs::canonical(root, ec);
  if (ec) return out;
  const fs::path real = fs::canonical(real_root / fs::path(std::string(relative)), ec);
  // A symlink inside the directory may point anywhere: serve only what resolves inside it.
  if (ec || !inside(real_root, real) || !fs::is_regular_file(real, ec)) return out;
  const std::uintmax_t size = fs::file_size(real, ec);
  if (ec) return out;
  if (size > max_bytes) {
    out.status = ReadStatus::kTooLarge;
    return out;
  }
  std::ifstream in(real, std::ios::binary);
  out.bytes.resize(static_cast<std::size_t>(size));
  in.read(out.bytes.data(), static_cast<std::streamsize>(size));
  if (!in || in.gcount() != static_cast<std::streamsize>(size)) {  // shrank or unreadable
    out.bytes.clear();
    return out;
  }
  out.status = ReadStatus::kOk;
  out.content_type = type;
  return out;
}

std::vector<std::string> listPngs(const fs::path& directory, std::size_t max_count) {
  std::vector<std::pair<fs::file_time_type, std::string>> found;
  std::error_code ec;
  for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= 4 || name.compare(name.size() - 4, 4, ".png") != 0 || !safeName(name)) {
      continue;
    }
    std::error_code entry_ec;
    if (!it->is_regular_file(entry_ec)) continue;
    const fs::file_time_type time = it->last_write_time(entry_ec);
    found.emplace_back(entry_ec ? fs::file_time_type::min() : time,
                       name.substr(0, name.size() - 4));
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second > b.second;
  });
  std::vector<std::string> names;
  for (std::size_t i = 0; i < found.size() && i < max_count; ++i) {
    names.push_back(std::move(found[i].second));
  }
  return names;
}

}  // namespace pickcell::service::http_files
