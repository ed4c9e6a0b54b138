// The files the status server hands out (records' PNGs, the calibration report): which names it
// accepts and how it reads them. A name is checked before it touches the file system, and the
// resolved path must lie inside the served directory, so no request reaches another file:
// "..", "/", "%2e%2e" (decoded or not), a leading dot, a symlink pointing out are all refused.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pickcell::service::http_files {

/// One path component the server serves: 1 to 128 of [A-Za-z0-9._-], starting with a letter or
/// digit (so never "." or "..", never hidden).
bool safeName(std::string_view name);

/// 1 to 4 safeName components joined by single '/' (no leading, trailing or double slash).
bool safeRelativePath(std::string_view path);

/// The Content-Type for a served file by its extension (.html, .svg, .png, .css, .js, .json,
/// .txt, .csv, .jpg); empty for any other extension, which is not served.
std::string contentTypeFor(std::string_view name);

enum class ReadStatus { kOk, kNotFound, kTooLarge };

struct ServedFile {
  ReadStatus status = ReadStatus::kNotFound;
  std::string bytes;
  std::string content_type;
};

/// Reads `root`/`relative` when `relative` is a safeRelativePath with a served extension and
/// the file is a regular file inside `root` once symlinks are resolved, of at most `max_bytes`.
/// Everything else is kNotFound (the caller answers 404 without saying which rule failed).
ServedFile readServedFile(const std::filesystem::path& root, std::string_view relative,
                          std::size_t max_bytes);

/// The names (without ".png") of the safeName PNG files directly in `directory`, newest first
/// (modification time, then name), at most `max_count`. Empty when the directory is missing.
std::vector<std::string> listPngs(const std::filesystem::path& directory, std::size_t max_count);

}  // namespace pickcell::service::http_files
