// Strict reading of the project's YAML files (target.yaml, camera.yaml, dataset.yaml, the
// calibration file, the daemon's configuration): unknown keys, keys given twice, wrong types,
// missing keys and non-finite numbers become pickcell::InputError naming the file, the line and
// the key path (e.g. "tags[1].pose.x"). A file that is not text (an image) is named as such.
#pragma once

#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "geometry/transform.hpp"

namespace pickcell::io::yaml_read {

/// 1-based line of a node in its file, 0 when unknown.
int lineOf(const YAML::Node& node);

/// "a.b" from "a" and "b"; just "b" when the prefix is empty.
std::string joinKey(const std::string& prefix, std::string_view key);

/// A number as short as it can be while reading back exactly (for messages and files).
std::string numberText(double value);

/// A value as a message shows it: quoted, on one line and at most about 40 bytes; a longer or
/// multi-line value is cut and its size given ("'image,x,y,z...' (16384 bytes on 201 lines)").
std::string shownScalar(std::string_view text);

/// Parses a file. A missing/unreadable file, a binary file (a PNG, JPEG, ... or any with a NUL
/// byte) or a syntax error is an InputError; `what` says what the file should contain, for the
/// message ("the target description").
YAML::Node loadFile(const std::string& path, std::string_view what);

/// Scalar conversions with the checks the project's files need. `key` is the full key path.
double toNumber(const YAML::Node& node, const std::string& file, const std::string& key);
int toInt(const YAML::Node& node, const std::string& file, const std::string& key);
bool toBool(const YAML::Node& node, const std::string& file, const std::string& key);
std::string toText(const YAML::Node& node, const std::string& file, const std::string& key);
/// A sequence of numbers; `count` 0 accepts any length.
std::vector<double> toNumbers(const YAML::Node& node, const std::string& file,
                              const std::string& key, std::size_t count);

/// Reads one YAML mapping, keeping the file name and key path for messages.
class MapReader {
 public:
  /// Throws InputError if `node` is not a mapping or holds a key twice.
  MapReader(YAML::Node node, std::string file, std::string path);

  /// Throws InputError for the first key not in `allowed`, listing the allowed keys.
  void allowOnly(std::initializer_list<std::string_view> allowed) const;

  bool has(std::string_view key) const;
  /// The value; throws InputError if the key is missing or has no value.
  YAML::Node get(std::string_view key) const;

  double number(std::string_view key) const;
  int integer(std::string_view key) const;
  bool flag(std::string_view key) const;
  std::string text(std::string_view key) const;
  std::vector<double> numbers(std::string_view key, std::size_t count) const;

  std::optional<double> optionalNumber(std::string_view key) const;
  std::optional<int> optionalInteger(std::string_view key) const;
  std::optional<bool> optionalFlag(std::string_view key) const;
  std::optional<std::string> optionalText(std::string_view key) const;

  /// A nested mapping.
  MapReader map(std::string_view key) const;

  /// Full key path of `key` in this map.
  std::string path(std::string_view key) const;
  const std::string& path() const { return path_; }
  const std::string& file() const { return file_; }
  const YAML::Node& node() const { return node_; }

  /// Throws InputError for `key` (its line if present, else the map's line).
  [[noreturn]] void fail(std::string_view key, const std::string& reason) const;

 private:
  YAML::Node node_;
  std::string file_;
  std::string path_;
};

/// A rigid transform written in a mapping, in either of the project's two forms:
/// {x, y, z, roll, pitch, yaw} (xyz_mm_rpy_deg; missing angles are 0) or {matrix: [16 numbers]}
/// (row-major, mm). Throws InputError naming the key for anything else or a non-rigid matrix.
geometry::Transform readTransform(const MapReader& map);

}  // namespace pickcell::io::yaml_read
