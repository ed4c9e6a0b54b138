#include "calibration/dataset.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "io/errors.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using io::yaml_read::MapReader;
using io::yaml_read::numberText;

std::string trim(std::string_view s) {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return std::string(s.substr(b, e - b));
}

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ",") + n;
  return out;
}

// One CSV record: comma-separated, fields trimmed; a field may be double-quoted ("" is a quote)
// so that image paths with commas work.
std::vector<std::string> splitRecord(std::string_view line, const std::string& file, int line_no) {
  std::vector<std::string> fields;
  std::string field;
  std::size_t i = 0;
  while (true) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    field.clear();
    if (i < line.size() && line[i] == '"') {
      ++i;
      bool closed = false;
      while (i < line.size()) {
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field += '"';
            i += 2;
            continue;
          }
          closed = true;
          ++i;
          break;
        }
        field += line[i++];
      }
      if (!closed) throw InputError(file, line_no, "", "a quoted field has no closing quote");
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      if (i < line.size() && line[i] != ',') {
        throw InputError(file, line_no, "", "unexpected text after a quoted field");
      }
      fields.push_back(field);
    } else {
      const std::size_t comma = line.find(',', i);
      const std::size_t end = comma == std::string_view::npos ? line.size() : comma;
      fields.push_back(trim(line.substr(i, end - i)));
      i = end;
    }
    if (i >= line.size()) break;
    ++i;  // the comma
    if (i == line.size()) {
      fields.emplace_back();  // trailing comma: an empty last field
      break;
    }
  }
  return fields;
}

bool parseNumber(const std::string& text, double& value) {
  if (text.empty()) return false;
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (*begin == '+') ++begin;  // from_chars does not take a leading '+'
  const auto result = std::from_chars(begin, end, value);
  return result.ec == std::errc() && result.ptr == end;
}

bool isMillimetreConvention(geometry::PoseConvention c) {
  return c == geometry::PoseConvention::kXyzMmRpyDeg ||
         c == geometry::PoseConvention::kXyzMmQuatWxyz || c == geometry::PoseConvention::kMatrix;
}

// Which convention a header names, if it names exactly one (for the "set pose_format" hint).
std::optional<geometry::PoseConvention> conventionOfHeader(const std::vector<std::string>& header) {
  std::set<std::string> have(header.begin(), header.end());
  have.erase("image");
  for (auto c : geometry::allPoseConventions()) {
    const auto names = geometry::columnNames(c);
    if (std::set<std::string>(names.begin(), names.end()) == have) return c;
  }
  return std::nullopt;
}

std::string readWholeFile(const fs::path& path, std::string_view what) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(path.string(), 0, "",
                     "file not found or not a regular file (expected " + std::string(what) + ")");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), 0, "", "cannot be opened for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

}  // namespace

std::string_view mountName(Mount mount) {
  return mount == Mount::kEyeInHand ? "eye_in_hand" : "eye_to_hand";
}

std::optional<Mount> parseMount(std::string_view name) {
  if (name == "eye_to_hand") return Mount::kEyeToHand;
  if (name == "eye_in_hand") return Mount::kEyeInHand;
  return std::nullopt;
}

std::string_view intrinsicsModeName(IntrinsicsMode mode) {
  switch (mode) {
    case IntrinsicsMode::kFixed:
      return "fixed";
    case IntrinsicsMode::kRefine:
      return "refine";
    case IntrinsicsMode::kEstimate:
      return "estimate";
  }
  return "unknown";
}

std::optional<IntrinsicsMode> parseIntrinsicsMode(std::string_view name) {
  if (name == "fixed") return IntrinsicsMode::kFixed;
  if (name == "refine") return IntrinsicsMode::kRefine;
  if (name == "estimate") return IntrinsicsMode::kEstimate;
  return std::nullopt;
}

std::vector<DatasetEntry> parsePosesCsv(std::string_view text, const std::string& file,
                                        geometry::PoseConvention format,
                                        const fs::path& image_dir) {
  const std::vector<std::string> pose_columns = geometry::columnNames(format);
  std::vector<std::string> expected_header = {"image"};
  expected_header.insert(expected_header.end(), pose_columns.begin(), pose_columns.end());
  const std::string expected_text = joinNames(expected_header);

  std::vector<DatasetEntry> entries;
  std::vector<int> value_column;  // per pose value, the field it comes from
  int image_column = -1;
  std::size_t field_count = 0;
  bool have_header = false;

  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  int line_no = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    const std::string line = trim(text.substr(pos, end - pos));
    ++line_no;
    pos = end + 1;
    if (line.empty() || line[0] == '#') {
      if (nl == std::string_view::npos) break;
      continue;
    }
    const std::vector<std::string> fields = splitRecord(line, file, line_no);
    if (!have_header) {
      have_header = true;
      std::set<std::string> seen;
      for (const auto& f : fields) {
        if (!seen.insert(f).second) {
          throw InputError(file, line_no, f, "column appears twice in the header");
        }
      }
      const bool matches = std::set<std::string>(fields.begin(), fields.end()) ==
                           std::set<std::string>(expected_header.begin(), expected_header.end());
      if (!matches) {
        std::string reason = "header is '" + joinNames(fields) + "', expected '" + expected_text +
                             "' (pose_format " + std::string(geometry::conventionName(format)) +
                             ")";
        double ignored = 0;
        if (!fields.empty() && parseNumber(fields.back(), ignored)) {
          reason += "; the first line must be the header";
        } else if (auto other = conventionOfHeader(fields); other && *other != format) {
          reason += "; these are the columns of pose_format " +
                    std::string(geometry::conventionName(*other)) +
                    ": set 'pose_format: " + std::string(geometry::conventionName(*other)) +
                    "' in dataset.yaml";
        }
        throw InputError(file, line_no, "", reason);
      }
      field_count = fields.size();
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (fields[i] == "image") image_column = static_cast<int>(i);
      }
      for (const auto& name : pose_columns) {
        const auto it = std::find(fields.begin(), fields.end(), name);
        value_column.push_back(static_cast<int>(it - fields.begin()));
      }
      if (nl == std::string_view::npos) break;
      continue;
    }
    if (fields.size() != field_count) {
      throw InputError(file, line_no, "",
                       "has " + std::to_string(fields.size()) + " fields, expected " +
                           std::to_string(field_count) + " (" + expected_text + ")");
    }
    DatasetEntry entry;
    entry.line = line_no;
    entry.image_text = fields[static_cast<std::size_t>(image_column)];
    if (entry.image_text.empty()) {
      throw InputError(file, line_no, "image", "is empty, expected an image path");
    }
    std::vector<double> values;
    for (std::size_t k = 0; k < pose_columns.size(); ++k) {
      const std::string& f = fields[static_cast<std::size_t>(value_column[k])];
      double v = 0;
      if (!parseNumber(f, v)) {
        throw InputError(file, line_no, pose_columns[k], "is '" + f + "', expected a number");
      }
      if (!std::isfinite(v)) {
        throw InputError(file, line_no, pose_columns[k], "is not finite, expected a finite number");
      }
      values.push_back(v);
    }
    try {
      entry.base_T_flange = geometry::fromValues(format, values);
    } catch (const std::invalid_argument& e) {
      throw InputError(file, line_no, "", std::string("the pose is invalid: ") + e.what());
    }
    const fs::path image(entry.image_text);
    entry.image = image.is_absolute() ? image : image_dir / image;
    entries.push_back(std::move(entry));
    if (nl == std::string_view::npos) break;
  }
  if (!have_header) {
    throw InputError(
        file, 0, "",
        "is empty, expected the header '" + expected_text + "' and one line per sample");
  }
  if (entries.empty()) {
    throw InputError(file, 0, "", "has a header but no samples, expected one line per sample");
  }

  // Unit slip: a flange is never within 10 mm of the base origin in every sample, nor beyond 10 m.
  const std::string format_name(geometry::conventionName(format));
  bool all_small = true;
  bool all_huge = true;
  for (const auto& e : entries) {
    const double t = e.base_T_flange.translation().norm();
    all_small = all_small && t < 10.0;
    all_huge = all_huge && t > 10000.0;
  }
  if (isMillimetreConvention(format) && all_small) {
    throw InputError(file, 0, "",
                     "every flange position is within 10 mm of the robot base, so the "
                     "translations look like metres, but pose_format " +
                         format_name +
                         " expects mm; convert them to mm or set a metre convention (e.g. "
                         "'pose_format: xyz_m_rotvec_rad' or 'xyz_m_thetau') in dataset.yaml");
  }
  if (!isMillimetreConvention(format) && all_huge) {
    throw InputError(file, 0, "",
                     "every flange position is more than 10 m from the robot base, so the "
                     "translations look like mm, but pose_format " +
                         format_name +
                         " expects metres; convert them to metres or set an mm convention (e.g. "
                         "'pose_format: xyz_mm_rpy_deg') in dataset.yaml");
  }
  return entries;
}

Dataset loadDataset(const fs::path& directory) {
  std::error_code ec;
  if (!fs::is_directory(directory, ec)) {
    throw InputError(directory.string(), 0, "",
                     "is not a directory (expected a dataset directory with target.yaml and "
                     "poses.csv)");
  }
  Dataset dataset;
  dataset.directory = directory;

  const fs::path dataset_file = directory / "dataset.yaml";
  if (fs::exists(dataset_file, ec)) {
    const std::string file = dataset_file.string();
    const YAML::Node root = io::yaml_read::loadFile(file, "dataset settings");
    const MapReader map(root, file, "");
    map.allowOnly({"mount", "pose_format", "robot_sigma_mm", "robot_sigma_deg"});
    if (auto m = map.optionalText("mount")) {
      const auto mount = parseMount(*m);
      if (!mount) map.fail("mount", "is '" + *m + "', expected eye_to_hand or eye_in_hand");
      dataset.mount = *mount;
    }
    if (auto f = map.optionalText("pose_format")) {
      const auto format = geometry::parsePoseConvention(*f);
      if (!format) {
        std::string list;
        for (auto c : geometry::allPoseConventions()) {
          list += (list.empty() ? "" : ", ") + std::string(geometry::conventionName(c));
        }
        map.fail("pose_format", "is '" + *f + "', expected one of " + list);
      }
      dataset.pose_format = *format;
    }
    for (const char* key : {"robot_sigma_mm", "robot_sigma_deg"}) {
      if (auto v = map.optionalNumber(key)) {
        if (*v < 0) map.fail(key, "is " + numberText(*v) + ", expected a noise level >= 0");
        (std::string_view(key) == "robot_sigma_mm" ? dataset.robot_sigma_mm
                                                   : dataset.robot_sigma_deg) = *v;
      }
    }
  }

  dataset.target = vision::loadTargetFile((directory / "target.yaml").string());

  const fs::path camera_file = directory / "camera.yaml";
  if (fs::exists(camera_file, ec)) dataset.camera = vision::loadCameraFile(camera_file);

  const fs::path poses = directory / "poses.csv";
  dataset.poses_file = poses.string();
  const std::string text =
      readWholeFile(poses, "a CSV file with a header and one line per (image, flange pose) sample");
  dataset.entries = parsePosesCsv(text, dataset.poses_file, dataset.pose_format, directory);
  return dataset;
}

}  // namespace pickcell::calibration
