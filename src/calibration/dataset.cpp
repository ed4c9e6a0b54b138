#include "calibration/dataset.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "io/errors.hpp"
#include "io/output_directory.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using io::yaml_read::MapReader;
using io::yaml_read::numberText;
using io::yaml_read::shownScalar;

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

enum class Parsed { kNumber, kNotANumber, kOutOfRange };

Parsed parseNumber(const std::string& text, double& value) {
  if (text.empty()) return Parsed::kNotANumber;
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (*begin == '+') ++begin;  // from_chars does not take a leading '+'
  const auto result = std::from_chars(begin, end, value);
  if (result.ptr != end) return Parsed::kNotANumber;
  if (result.ec == std::errc::result_out_of_range) return Parsed::kOutOfRange;
  return result.ec == std::errc() ? Parsed::kNumber : Parsed::kNotANumber;
}

bool isMillimetreConvention(geometry::PoseConvention c) {
  return c == geometry::PoseConvention::kXyzMmRpyDeg ||
         c == geometry::PoseConvention::kXyzMmQuatWxyz || c == geometry::PoseConvention::kMatrix;
}

// The convention with the same columns (so the same rotation numbers) in the other length unit:
// xyz_mm_quat_wxyz / xyz_m_quat_xyzw and matrix / matrix_m. Roll-pitch-yaw (mm only), rotation
// vectors and theta-u (metres only) have none: their unit hints say to convert instead.
std::optional<geometry::PoseConvention> unitTwin(geometry::PoseConvention c) {
  const auto names = geometry::columnNames(c);
  const std::set<std::string> columns(names.begin(), names.end());
  for (auto other : geometry::allPoseConventions()) {
    const auto other_names = geometry::columnNames(other);
    if (isMillimetreConvention(other) != isMillimetreConvention(c) &&
        std::set<std::string>(other_names.begin(), other_names.end()) == columns) {
      return other;
    }
  }
  return std::nullopt;
}

// What to do about translations in the other length unit: the twin to set in dataset.yaml, or,
// without one, the factor to convert by (e.g. "divide them by 1000: no pose_format reads tux,
// tuy, tuz with translations in mm").
std::string unitFix(geometry::PoseConvention c) {
  const bool mm = isMillimetreConvention(c);
  if (const auto twin = unitTwin(c)) {
    return "convert them to " + std::string(mm ? "mm" : "metres") + " or set 'pose_format: " +
           std::string(geometry::conventionName(*twin)) + "' in dataset.yaml";
  }
  const auto names = geometry::columnNames(c);
  std::string rotation;
  for (std::size_t k = 3; k < names.size(); ++k) rotation += (k > 3 ? ", " : "") + names[k];
  return std::string(mm ? "multiply them by 1000" : "divide them by 1000") +
         ": no pose_format reads " + rotation + " with translations in " +
         (mm ? "metres" : "mm");
}

// Which convention a header names (for the "set pose_format" hint). Columns are found by name in
// any order, so conventions with the same set of names (matrix / matrix_m, xyz_mm_quat_wxyz /
// xyz_m_quat_xyzw) cannot be told apart by the header: the first in allPoseConventions(), the mm
// one, is taken, and the hint names the metre twin beside it (see unitTwin).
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

// What poses.csv must hold for one pose_format.
struct PosesFormat {
  std::string file;
  geometry::PoseConvention convention;
  std::vector<std::string> columns;  ///< the pose columns, in the convention's order
  std::vector<std::string> header;   ///< "image" and the pose columns
  std::string header_text;           ///< the header as it is written: image,x,y,...
};

PosesFormat posesFormat(const std::string& file, geometry::PoseConvention convention) {
  PosesFormat f{file, convention, geometry::columnNames(convention), {"image"}, ""};
  f.header.insert(f.header.end(), f.columns.begin(), f.columns.end());
  f.header_text = joinNames(f.header);
  return f;
}

// Where each column of the file is.
struct CsvHeader {
  std::size_t field_count = 0;
  std::size_t image_column = 0;
  std::vector<std::size_t> value_column;  ///< per pose column, the field it is in
};

// One line that holds a record (not blank, not a # comment), trimmed, with its line number.
struct CsvLine {
  int number = 0;
  std::string text;
};

std::vector<CsvLine> recordLines(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  std::vector<CsvLine> lines;
  int number = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    std::string line = trim(text.substr(pos, end - pos));
    ++number;
    if (!line.empty() && line[0] != '#') lines.push_back({number, std::move(line)});
    if (nl == std::string_view::npos) break;
    pos = nl + 1;
  }
  return lines;
}

// Why a header with the right column names missing or extra is wrong, with a hint if it is a
// data row or another convention's header.
std::string headerMismatch(const std::vector<std::string>& fields, const PosesFormat& f) {
  std::string reason = "header is '" + joinNames(fields) + "', expected '" + f.header_text +
                       "' (pose_format " + std::string(geometry::conventionName(f.convention)) +
                       ")";
  double ignored = 0;
  if (!fields.empty() && parseNumber(fields.back(), ignored) == Parsed::kNumber) {
    reason += "; the first line must be the header";
  } else if (auto other = conventionOfHeader(fields); other && *other != f.convention) {
    const std::string name(geometry::conventionName(*other));
    reason += "; these are the columns of pose_format " + name + ": set 'pose_format: " + name +
              "' in dataset.yaml";
    if (const auto twin = unitTwin(*other)) {
      reason += " (or 'pose_format: " + std::string(geometry::conventionName(*twin)) +
                "' if the translations are in " +
                (isMillimetreConvention(*twin) ? "mm" : "metres") + ")";
    }
  }
  return reason;
}

CsvHeader readHeader(const CsvLine& line, const PosesFormat& f) {
  const std::vector<std::string> fields = splitRecord(line.text, f.file, line.number);
  std::set<std::string> seen;
  for (const auto& name : fields) {
    if (!seen.insert(name).second) {
      throw InputError(f.file, line.number, name, "column appears twice in the header");
    }
  }
  if (seen != std::set<std::string>(f.header.begin(), f.header.end())) {
    throw InputError(f.file, line.number, "", headerMismatch(fields, f));
  }
  CsvHeader header;
  header.field_count = fields.size();
  header.image_column =
      static_cast<std::size_t>(std::find(fields.begin(), fields.end(), "image") - fields.begin());
  for (const auto& name : f.columns) {
    const auto it = std::find(fields.begin(), fields.end(), name);
    header.value_column.push_back(static_cast<std::size_t>(it - fields.begin()));
  }
  return header;
}

// The largest magnitude a pose value can have: beyond it the number is a typo or garbage (1e300),
// refused here rather than left to fail the solver. Positions: 1 km; angles: two turns;
// quaternion and rotation-matrix entries: 1 (with the conventions' tolerance).
std::pair<double, std::string> valueLimit(geometry::PoseConvention c, const std::string& column) {
  using geometry::PoseConvention;
  const bool position = column == "x" || column == "y" || column == "z" || column == "tx" ||
                        column == "ty" || column == "tz" || column == "m03" || column == "m13" ||
                        column == "m23";
  if (position && !isMillimetreConvention(c)) {
    return {1e3, "1000 m (1 km; for values in mm, " + unitFix(c) + ")"};
  }
  if (position) return {1e6, "1000000 mm (1 km)"};
  if (c == PoseConvention::kXyzMmRpyDeg) return {720, "720 deg (two turns)"};
  if (c == PoseConvention::kXyzMRotvecRad || c == PoseConvention::kXyzMThetau) {
    return {4 * std::numbers::pi, "12.566 rad (two turns)"};
  }
  if (c == PoseConvention::kXyzMmQuatWxyz || c == PoseConvention::kXyzMQuatXyzw) {
    return {1.001, "1 (a unit quaternion)"};
  }
  return {1.001, "1 (a rotation matrix)"};
}

double readValue(const std::string& text, const std::string& column, const PosesFormat& f,
                 int line) {
  double v = 0;
  const Parsed parsed = parseNumber(text, v);
  if (parsed == Parsed::kNotANumber) {
    throw InputError(f.file, line, column, "is '" + text + "', expected a number");
  }
  if (parsed == Parsed::kNumber && !std::isfinite(v)) {
    throw InputError(f.file, line, column, "is not finite, expected a finite number");
  }
  const auto [limit, limit_text] = valueLimit(f.convention, column);
  if (parsed == Parsed::kOutOfRange || std::abs(v) > limit) {
    const std::string range = parsed == Parsed::kOutOfRange ? " (beyond a double's range)" : "";
    throw InputError(f.file, line, column,
                     "is '" + text + "'" + range + ", expected |" + column + "| <= " + limit_text);
  }
  return v;
}

// One sample; `values` gets the pose numbers as written, in the convention's order.
DatasetEntry readRow(const CsvLine& line, const CsvHeader& header, const PosesFormat& f,
                     const fs::path& image_dir, std::vector<double>& values) {
  const std::vector<std::string> fields = splitRecord(line.text, f.file, line.number);
  if (fields.size() != header.field_count) {
    throw InputError(f.file, line.number, "",
                     "has " + std::to_string(fields.size()) + " fields, expected " +
                         std::to_string(header.field_count) + " (" + f.header_text + ")");
  }
  DatasetEntry entry;
  entry.line = line.number;
  entry.image_text = fields[header.image_column];
  if (entry.image_text.empty()) {
    throw InputError(f.file, line.number, "image", "is empty, expected an image path");
  }
  values.clear();
  for (std::size_t k = 0; k < f.columns.size(); ++k) {
    values.push_back(readValue(fields[header.value_column[k]], f.columns[k], f, line.number));
  }
  try {
    entry.base_T_flange = geometry::fromValues(f.convention, values);
  } catch (const std::invalid_argument& e) {
    throw InputError(f.file, line.number, "", std::string("the pose is invalid: ") + e.what());
  }
  const fs::path image(entry.image_text);
  entry.image = image.is_absolute() ? image : image_dir / image;
  return entry;
}

// Each image once: a repeated row, or one image with two poses, is a mistake in the file.
// `index` maps each image read so far (normalised) to its place in `entries`.
using ImageIndex = std::map<fs::path, std::size_t>;

void checkNotRepeated(const DatasetEntry& entry, const std::vector<DatasetEntry>& entries,
                      ImageIndex& index, const std::string& file) {
  const auto [it, first] = index.emplace(entry.image.lexically_normal(), entries.size());
  if (first) return;
  const DatasetEntry& earlier = entries[it->second];
  const std::string where = "line " + std::to_string(earlier.line);
  if (earlier.base_T_flange.matrix() == entry.base_T_flange.matrix()) {
    throw InputError(file, entry.line, "image",
                     "repeats " + where + " (image '" + entry.image_text +
                         "', same pose), expected each image once");
  }
  throw InputError(file, entry.line, "image",
                   "is '" + entry.image_text + "' again (" + where +
                       " has it with another pose), expected one pose per image");
}

// Length unit slip: a flange is never within 10 mm of the base origin in every sample, nor beyond
// 10 m. The message names the pose_format the numbers look like.
void checkUnits(const std::vector<DatasetEntry>& entries, const PosesFormat& f) {
  const std::string format_name(geometry::conventionName(f.convention));
  bool all_small = true;
  bool all_huge = true;
  for (const auto& e : entries) {
    const double t = e.base_T_flange.translation().norm();
    all_small = all_small && t < 10.0;
    all_huge = all_huge && t > 10000.0;
  }
  if (isMillimetreConvention(f.convention) && all_small) {
    throw InputError(f.file, 0, "",
                     "every flange position is within 10 mm of the robot base, so the "
                     "translations look like metres given as millimetres, but pose_format " +
                         format_name + " expects mm; " + unitFix(f.convention));
  }
  if (!isMillimetreConvention(f.convention) && all_huge) {
    throw InputError(f.file, 0, "",
                     "every flange position is more than 10 m from the robot base, so the "
                     "translations look like millimetres given as metres, but pose_format " +
                         format_name + " expects metres; " + unitFix(f.convention));
  }
}

// Angle unit slip, radians given as degrees (xyz_mm_rpy_deg, the one degree convention). The rule
// is kept conservative; the file is refused only when all of these hold:
//   1. at least 3 samples;
//   2. every roll, pitch and yaw of every row, as written, is within +-pi (radians' range);
//   3. some angle is beyond 2.5 in magnitude (143 deg as radians: a flange pointing down has roll
//      near +-pi);
//   4. read as radians, some sample's orientation is more than 1 rad from the first sample's.
// Degree data meeting 1-4 stays within a few degrees (all angles under 3.2 deg) of the identity,
// far too little rotation to calibrate from, so real degree data, even with small angles (a
// verification set holding one orientation), is not refused. The error names the row and column of
// the largest angle.
void checkAngleUnits(const std::vector<DatasetEntry>& entries,
                     const std::vector<std::vector<double>>& values, const PosesFormat& f) {
  if (f.convention != geometry::PoseConvention::kXyzMmRpyDeg || entries.size() < 3) return;
  constexpr double kRadianRange = std::numbers::pi + 1e-6;
  std::size_t max_row = 0;
  std::size_t max_column = 3;
  double spread_rad = 0;
  const auto asRadians = [&](std::size_t i) -> geometry::Matrix3 {
    const auto& v = values[i];
    using geometry::radToDeg;
    return geometry::fromXyzMmRpyDeg({0, 0, 0, radToDeg(v[3]), radToDeg(v[4]), radToDeg(v[5])})
        .linear();
  };
  const geometry::Matrix3 first = asRadians(0);
  for (std::size_t i = 0; i < values.size(); ++i) {
    for (std::size_t k = 3; k < 6; ++k) {
      if (std::abs(values[i][k]) > kRadianRange) return;
      if (std::abs(values[i][k]) > std::abs(values[max_row][max_column])) {
        max_row = i;
        max_column = k;
      }
    }
    spread_rad = std::max(spread_rad, Eigen::AngleAxisd(first.transpose() * asRadians(i)).angle());
  }
  const double largest = values[max_row][max_column];
  if (std::abs(largest) <= 2.5 || spread_rad <= 1.0) return;
  throw InputError(
      f.file, entries[max_row].line, f.columns[max_column],
      "is " + numberText(largest) +
          ": every roll, pitch and yaw in the file is within +-pi and, read as radians, the "
          "orientations span " +
          numberText(std::round(spread_rad * 100) / 100) +
          " rad, so the angles look like radians given as degrees, but pose_format "
          "xyz_mm_rpy_deg expects degrees; convert them to degrees (multiply by 57.2958): no "
          "pose_format takes roll, pitch and yaw in radians");
}

// dataset.yaml: mount, pose_format and the robot noise.
void readSettings(const fs::path& dataset_file, Dataset& dataset) {
  const std::string file = dataset_file.string();
  const YAML::Node root = io::yaml_read::loadFile(file, "dataset settings");
  const MapReader map(root, file, "");
  map.allowOnly({"mount", "pose_format", "robot_sigma_mm", "robot_sigma_deg"});
  if (auto m = map.optionalText("mount")) {
    const auto mount = parseMount(*m);
    if (!mount) {
      map.fail("mount", "is " + shownScalar(*m) + ", expected eye_to_hand or eye_in_hand");
    }
    dataset.mount = *mount;
  }
  if (auto f = map.optionalText("pose_format")) {
    const auto format = geometry::parsePoseConvention(*f);
    if (!format) {
      std::string list;
      for (auto c : geometry::allPoseConventions()) {
        list += (list.empty() ? "" : ", ") + std::string(geometry::conventionName(c));
      }
      map.fail("pose_format", "is " + shownScalar(*f) + ", expected one of " + list);
    }
    dataset.pose_format = *format;
  }
  // A robot whose poses scatter by more than 100 mm or 30 deg (1 sigma) cannot be calibrated:
  // such a value is a typo or another unit.
  for (const char* key : {"robot_sigma_mm", "robot_sigma_deg"}) {
    if (auto v = map.optionalNumber(key)) {
      const bool mm = std::string_view(key) == "robot_sigma_mm";
      if (*v < 0 || *v > (mm ? 100.0 : 30.0)) {
        map.fail(key, "is " + numberText(*v) + ", expected a noise level 0.." +
                          (mm ? "100 (mm)" : "30 (deg)") + ", 1 sigma per axis");
      }
      (mm ? dataset.robot_sigma_mm : dataset.robot_sigma_deg) = *v;
    }
  }
}

}  // namespace

void checkIntrinsicsMode(const Dataset& dataset, IntrinsicsMode mode) {
  if (mode != IntrinsicsMode::kFixed || !dataset.camera || dataset.camera->calibrated) return;
  throw InputError(dataset.camera_file, dataset.camera_calibrated_line, "calibrated",
                   "is false (nominal values), but --intrinsics fixed would use them as they "
                   "are; use --intrinsics refine (the default for calibrated: false) or "
                   "estimate, or set calibrated: true if these are a calibration's values");
}

std::string solverFailureHint(const Dataset& dataset, Status status) {
  const bool set = !dataset.settings_file.empty();
  const std::string source =
      set ? "see " + dataset.settings_file
          : "the default: " + dataset.directory.string() + " has no dataset.yaml";
  if (status == Status::kDegenerateMotion) {
    return "the flange poses are those of " + dataset.poses_file + ", read as pose_format " +
           std::string(geometry::conventionName(dataset.pose_format)) + " (" + source +
           "); if the robot did turn between the images, check that file's rotation columns "
           "and the pose_format";
  }
  if (status == Status::kNoConvergence) {
    return "check dataset.yaml's mount (eye_to_hand / eye_in_hand), the usual cause: the "
           "dataset was solved as " +
           std::string(mountName(dataset.mount)) + " (" + source + ")";
  }
  return "";
}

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
  const PosesFormat f = posesFormat(file, format);
  const std::vector<CsvLine> lines = recordLines(text);
  if (lines.empty()) {
    throw InputError(
        file, 0, "",
        "is empty, expected the header '" + f.header_text + "' and one line per sample");
  }
  const CsvHeader header = readHeader(lines.front(), f);
  std::vector<DatasetEntry> entries;
  ImageIndex images;
  std::vector<std::vector<double>> values(lines.size() - 1);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    DatasetEntry entry = readRow(lines[i], header, f, image_dir, values[i - 1]);
    checkNotRepeated(entry, entries, images, file);
    entries.push_back(std::move(entry));
  }
  if (entries.empty()) {
    throw InputError(file, 0, "", "has a header but no samples, expected one line per sample");
  }
  checkUnits(entries, f);
  checkAngleUnits(entries, values, f);
  return entries;
}

Dataset loadDataset(const fs::path& directory) {
  std::error_code ec;
  if (!fs::is_directory(directory, ec)) {
    throw InputError(directory.string(), 0, "",
                     io::whyNotADirectory(directory) +
                         ", expected a dataset directory with target.yaml and poses.csv");
  }
  Dataset dataset;
  dataset.directory = directory;

  const fs::path dataset_file = directory / "dataset.yaml";
  if (fs::exists(dataset_file, ec)) {
    readSettings(dataset_file, dataset);
    dataset.settings_file = dataset_file.string();
  }

  dataset.target = vision::loadTargetFile((directory / "target.yaml").string());

  const fs::path camera_file = directory / "camera.yaml";
  if (fs::exists(camera_file, ec)) {
    dataset.camera = vision::loadCameraFile(camera_file);
    dataset.camera_file = camera_file.string();
    const YAML::Node root = io::yaml_read::loadFile(dataset.camera_file, "camera intrinsics");
    dataset.camera_calibrated_line = io::yaml_read::lineOf(root["calibrated"]);
  }

  const fs::path poses = directory / "poses.csv";
  dataset.poses_file = poses.string();
  const std::string text =
      readWholeFile(poses, "a CSV file with a header and one line per (image, flange pose) sample");
  dataset.entries = parsePosesCsv(text, dataset.poses_file, dataset.pose_format, directory);
  return dataset;
}

}  // namespace pickcell::calibration
