#include "io/yaml_read.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "io/errors.hpp"
#include "geometry/pose_convention.hpp"

namespace pickcell::io::yaml_read {
namespace {

std::string kindName(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    case YAML::NodeType::Null:
      return "nothing";
    case YAML::NodeType::Scalar:
      return shownScalar(node.Scalar());
    default:
      return "nothing";
  }
}

// What a file that is not text at all is (an image given where a YAML file is expected), from
// its first bytes; empty for text. Named, so the message is not a parser's complaint about a byte.
std::string binaryKind(std::string_view bytes) {
  using namespace std::string_view_literals;
  static constexpr std::pair<std::string_view, std::string_view> kSignatures[] = {
      {"\x89PNG\r\n\x1a\n"sv, "a PNG image"sv},
      {"\xFF\xD8\xFF"sv, "a JPEG image"sv},
      {"II*\0"sv, "a TIFF image"sv},
      {"MM\0*"sv, "a TIFF image"sv},
      {"\x1F\x8B"sv, "a gzip archive"sv},
      {"PK\x03\x04"sv, "a zip archive"sv},
      {"%PDF-"sv, "a PDF document"sv}};
  for (const auto& [magic, name] : kSignatures) {
    if (bytes.substr(0, magic.size()) == magic) return std::string(name);
  }
  // UTF-16 and UTF-32 text (which YAML allows) holds NUL bytes: only with its byte order mark.
  const bool wide = bytes.substr(0, 2) == "\xFF\xFE"sv || bytes.substr(0, 2) == "\xFE\xFF"sv ||
                    bytes.substr(0, 4) == "\0\0\xFE\xFF"sv;
  const std::size_t nul = bytes.find('\0');
  if (wide || nul == std::string_view::npos) return "";
  return "a binary file (a NUL byte at offset " + std::to_string(nul) + ")";
}

std::string readBytes(const std::string& path, std::string_view what) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (!in) throw InputError(path, 0, "", "cannot be read (expected " + std::string(what) + ")");
  return bytes.str();
}

void requireScalar(const YAML::Node& node, const std::string& file, const std::string& key,
                   std::string_view expected) {
  if (!node.IsDefined() || node.IsNull()) {
    throw InputError(file, lineOf(node), key, "has no value, expected " + std::string(expected));
  }
  if (!node.IsScalar()) {
    throw InputError(file, lineOf(node), key,
                     "is " + kindName(node) + ", expected " + std::string(expected));
  }
}

// yaml-cpp keeps both entries of a key given twice and a lookup finds the first, so the second
// would be ignored without a word: refused, naming both lines.
void refuseRepeatedKeys(const YAML::Node& map, const std::string& file, const std::string& path) {
  std::map<std::string, int> first_line;
  for (auto it = map.begin(); it != map.end(); ++it) {
    if (!it->first.IsScalar()) continue;
    const auto [first, fresh] = first_line.emplace(it->first.Scalar(), lineOf(it->first));
    if (!fresh) {
      throw InputError(file, lineOf(it->first), joinKey(path, it->first.Scalar()),
                       "is given twice (first at line " + std::to_string(first->second) +
                           "), expected each key once");
    }
  }
}

}  // namespace

std::string shownScalar(std::string_view text) {
  constexpr std::size_t kShown = 40;
  const auto control = [](char c) { return static_cast<unsigned char>(c) < 0x20; };
  std::size_t end = std::min(text.size(), kShown);
  end = static_cast<std::size_t>(std::find_if(text.begin(), text.begin() + end, control) -
                                 text.begin());
  if (end == text.size()) return "'" + std::string(text) + "'";
  // Not inside a UTF-8 sequence: back to the start of the character.
  while (end > 0 && (static_cast<unsigned char>(text[end]) & 0xC0) == 0x80) --end;
  const auto lines = std::count(text.begin(), text.end(), '\n') + (text.back() == '\n' ? 0 : 1);
  return "'" + std::string(text.substr(0, end)) + "...' (" + std::to_string(text.size()) +
         " bytes" + (lines > 1 ? " on " + std::to_string(lines) + " lines" : std::string()) + ")";
}

int lineOf(const YAML::Node& node) {
  if (!node.IsDefined()) return 0;
  const YAML::Mark mark = node.Mark();
  return mark.is_null() ? 0 : mark.line + 1;
}

std::string joinKey(const std::string& prefix, std::string_view key) {
  if (prefix.empty()) return std::string(key);
  return prefix + "." + std::string(key);
}

std::string numberText(double value) {
  if (!std::isfinite(value)) return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

YAML::Node loadFile(const std::string& path, std::string_view what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path, 0, "",
                     "file not found or not a regular file (expected " + std::string(what) + ")");
  }
  const std::string bytes = readBytes(path, what);
  if (const std::string kind = binaryKind(bytes); !kind.empty()) {
    throw InputError(path, 0, "",
                     "is " + kind + ", not a YAML text file (expected " + std::string(what) + ")");
  }
  try {
    return YAML::Load(bytes);
  } catch (const YAML::ParserException& e) {
    throw InputError(path, e.mark.is_null() ? 0 : e.mark.line + 1, "",
                     "is not valid YAML: " + e.msg);
  }
}

double toNumber(const YAML::Node& node, const std::string& file, const std::string& key) {
  requireScalar(node, file, key, "a number");
  double value = 0;
  if (!YAML::convert<double>::decode(node, value)) {
    throw InputError(file, lineOf(node), key, "is " + kindName(node) + ", expected a number");
  }
  if (!std::isfinite(value)) {
    throw InputError(file, lineOf(node), key, "is not finite, expected a finite number");
  }
  return value;
}

int toInt(const YAML::Node& node, const std::string& file, const std::string& key) {
  requireScalar(node, file, key, "an integer");
  int value = 0;
  if (!YAML::convert<int>::decode(node, value)) {
    throw InputError(file, lineOf(node), key, "is " + kindName(node) + ", expected an integer");
  }
  return value;
}

bool toBool(const YAML::Node& node, const std::string& file, const std::string& key) {
  requireScalar(node, file, key, "true or false");
  bool value = false;
  if (!YAML::convert<bool>::decode(node, value)) {
    throw InputError(file, lineOf(node), key, "is " + kindName(node) + ", expected true or false");
  }
  return value;
}

std::string toText(const YAML::Node& node, const std::string& file, const std::string& key) {
  requireScalar(node, file, key, "a text value");
  return node.Scalar();
}

std::vector<double> toNumbers(const YAML::Node& node, const std::string& file,
                              const std::string& key, std::size_t count) {
  const std::string expected = count == 0 ? std::string("a list of numbers")
                                          : "a list of " + std::to_string(count) + " numbers";
  if (!node.IsDefined() || node.IsNull()) {
    throw InputError(file, lineOf(node), key, "has no value, expected " + expected);
  }
  if (!node.IsSequence()) {
    throw InputError(file, lineOf(node), key, "is " + kindName(node) + ", expected " + expected);
  }
  if (count != 0 && node.size() != count) {
    throw InputError(file, lineOf(node), key,
                     "has " + std::to_string(node.size()) + " entries, expected " + expected);
  }
  std::vector<double> values;
  values.reserve(node.size());
  for (std::size_t i = 0; i < node.size(); ++i) {
    values.push_back(toNumber(node[i], file, key + "[" + std::to_string(i) + "]"));
  }
  return values;
}

MapReader::MapReader(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {
  if (!node_.IsMap()) {
    const std::string what = path_.empty() ? std::string("the file") : "key '" + path_ + "'";
    // An empty file parses as null; say so plainly.
    const std::string is =
        node_.IsNull() || !node_.IsDefined() ? "is empty" : "is " + kindName(node_);
    throw InputError(file_, lineOf(node_), "", what + " " + is + ", expected a mapping of keys");
  }
  refuseRepeatedKeys(node_, file_, path_);
}

void MapReader::allowOnly(std::initializer_list<std::string_view> allowed) const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string name = it->first.IsScalar() ? it->first.Scalar() : std::string("?");
    bool known = false;
    for (std::string_view a : allowed) known = known || a == name;
    if (!known) {
      std::string list;
      for (std::string_view a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw InputError(file_, lineOf(it->first), path(name),
                       "is not a known key here (allowed: " + list + ")");
    }
  }
}

bool MapReader::has(std::string_view key) const {
  const YAML::Node& n = node_;
  return n[std::string(key)].IsDefined();
}

YAML::Node MapReader::get(std::string_view key) const {
  const YAML::Node& n = node_;
  YAML::Node value = n[std::string(key)];
  if (!value.IsDefined()) {
    throw InputError(file_, lineOf(node_), path(key), "is missing");
  }
  return value;
}

double MapReader::number(std::string_view key) const {
  return toNumber(get(key), file_, path(key));
}
int MapReader::integer(std::string_view key) const {
  return toInt(get(key), file_, path(key));
}
bool MapReader::flag(std::string_view key) const {
  return toBool(get(key), file_, path(key));
}
std::string MapReader::text(std::string_view key) const {
  return toText(get(key), file_, path(key));
}
std::vector<double> MapReader::numbers(std::string_view key, std::size_t count) const {
  return toNumbers(get(key), file_, path(key), count);
}

std::optional<double> MapReader::optionalNumber(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return number(key);
}
std::optional<int> MapReader::optionalInteger(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return integer(key);
}
std::optional<bool> MapReader::optionalFlag(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return flag(key);
}
std::optional<std::string> MapReader::optionalText(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return text(key);
}

MapReader MapReader::map(std::string_view key) const {
  const YAML::Node value = get(key);
  if (!value.IsMap()) {
    throw InputError(file_, lineOf(value), path(key),
                     "is " + kindName(value) + ", expected a mapping of keys");
  }
  return MapReader(value, file_, path(key));
}

std::string MapReader::path(std::string_view key) const {
  return joinKey(path_, key);
}

void MapReader::fail(std::string_view key, const std::string& reason) const {
  const YAML::Node& n = node_;
  const YAML::Node value = n[std::string(key)];
  const int line = value.IsDefined() ? lineOf(value) : lineOf(node_);
  throw InputError(file_, line, path(key), reason);
}

geometry::Transform readTransform(const MapReader& map) {
  if (map.has("matrix")) {
    map.allowOnly({"matrix"});
    const std::vector<double> m = map.numbers("matrix", 16);
    try {
      return geometry::fromValues(geometry::PoseConvention::kMatrix, m);
    } catch (const std::invalid_argument& e) {
      map.fail("matrix", std::string("is not a rigid transform: ") + e.what());
    }
  }
  map.allowOnly({"x", "y", "z", "roll", "pitch", "yaw"});
  geometry::XyzRpy p;
  p.x_mm = map.number("x");
  p.y_mm = map.number("y");
  p.z_mm = map.number("z");
  p.roll_deg = map.optionalNumber("roll").value_or(0);
  p.pitch_deg = map.optionalNumber("pitch").value_or(0);
  p.yaw_deg = map.optionalNumber("yaw").value_or(0);
  return geometry::fromXyzMmRpyDeg(p);
}

}  // namespace pickcell::io::yaml_read
