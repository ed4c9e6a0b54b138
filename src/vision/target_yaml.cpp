// target.yaml: parsing and validation of a target description.
#include <array>
#include <cmath>
#include <set>
#include <string>

#include <yaml-cpp/yaml.h>

#include "geometry/pose_convention.hpp"
#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {

namespace yaml_read = io::yaml_read;
namespace {

using yaml_read::MapReader;

struct FamilyInfo {
  std::string_view name;
  int codes;  ///< number of valid ids; 0 when not checked
};

// ViSP's non-deprecated families. Code counts for the common ones catch a mistyped id.
constexpr std::array<FamilyInfo, 8> kFamilies = {{{"36h11", 587},
                                                  {"25h9", 35},
                                                  {"16h5", 30},
                                                  {"circle21h7", 0},
                                                  {"circle49h12", 0},
                                                  {"custom48h12", 0},
                                                  {"standard41h12", 0},
                                                  {"standard52h13", 0}}};

std::string typeList() {
  std::string list;
  for (auto t : {TargetType::kCirclesAsymmetric, TargetType::kCirclesSymmetric,
                 TargetType::kChessboard, TargetType::kAprilTag, TargetType::kCharuco}) {
    list += (list.empty() ? "" : ", ") + std::string(targetTypeName(t));
  }
  return list;
}

int gridCount(const MapReader& map, std::string_view key) {
  const int n = map.integer(key);
  if (n < 2) map.fail(key, "is " + std::to_string(n) + ", expected at least 2");
  if (n > 1000) map.fail(key, "is " + std::to_string(n) + ", expected at most 1000");
  return n;
}

double positiveLength(const MapReader& map, std::string_view key) {
  const double v = map.number(key);
  // No board is 10 m across: beyond, the number is a typo (1e300) the detector would not name.
  if (v <= 0 || v > 1e4) {
    map.fail(key, "is " + yaml_read::numberText(v) + ", expected a length > 0 and <= 10000 (mm)");
  }
  return v;
}

geometry::Transform readTagPlacement(const MapReader& tag) {
  if (tag.has("pose") == tag.has("matrix")) {
    tag.fail(tag.has("pose") ? "matrix" : "pose",
             "give exactly one of 'pose' ({x, y, z, roll, pitch, yaw}, mm/deg) or 'matrix' "
             "(16 numbers, row-major, mm) to place the tag on the board");
  }
  if (tag.has("pose")) return yaml_read::readTransform(tag.map("pose"));
  const std::vector<double> m = tag.numbers("matrix", 16);
  try {
    return geometry::fromValues(geometry::PoseConvention::kMatrix, m);
  } catch (const std::invalid_argument& e) {
    tag.fail("matrix", std::string("is invalid: ") + e.what());
  }
}

// The number of valid ids of `family` (0: not checked); fails for a family ViSP does not know.
int familyCodes(const MapReader& map, const std::string& family) {
  for (const auto& f : kFamilies) {
    if (f.name == family) return f.codes;
  }
  std::string list;
  for (const auto& f : kFamilies) list += (list.empty() ? "" : ", ") + std::string(f.name);
  map.fail("family", "is '" + family + "', expected one of " + list);
}

void checkTagId(const MapReader& m, int id, int codes, const std::string& family) {
  if (id < 0 || (codes > 0 && id >= codes)) {
    m.fail("id", "is " + std::to_string(id) + ", expected an id of family " + family +
                     (codes > 0 ? " (0.." + std::to_string(codes - 1) + ")" : " (>= 0)"));
  }
}

// The `tags` list: {id, size_mm (else `default_size` when > 0), pose or matrix} per tag.
void parseTagList(const MapReader& map, int codes, double default_size, TargetSpec& target) {
  const YAML::Node list = map.get("tags");
  if (!list.IsSequence() || list.size() == 0) {
    map.fail("tags",
             "expected a non-empty list of {id, size_mm, pose: {x, y, z, roll, pitch, yaw}}");
  }
  std::set<int> seen;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const MapReader tag(list[i], map.file(), map.path("tags") + "[" + std::to_string(i) + "]");
    tag.allowOnly({"id", "size_mm", "pose", "matrix"});
    AprilTagSpec spec;
    spec.id = tag.integer("id");
    checkTagId(tag, spec.id, codes, target.family);
    if (!seen.insert(spec.id).second) {
      tag.fail("id", "is " + std::to_string(spec.id) + ", which an earlier tag already has");
    }
    if (tag.has("size_mm")) {
      spec.size_mm = positiveLength(tag, "size_mm");
    } else if (default_size > 0) {
      spec.size_mm = default_size;
    } else {
      tag.fail("size_mm", "is missing (side of the tag's black square, mm)");
    }
    spec.board_T_tag = readTagPlacement(tag);
    target.tags.push_back(spec);
  }
}

void parseAprilTags(const MapReader& map, TargetSpec& target) {
  map.allowOnly({"type", "family", "size_mm", "id", "tags"});
  target.family = map.optionalText("family").value_or("36h11");
  const int codes = familyCodes(map, target.family);
  // 0: no board-wide tag size given.
  const double default_size = map.has("size_mm") ? positiveLength(map, "size_mm") : 0.0;

  if (map.has("tags") == map.has("id")) {
    map.fail(map.has("id") ? "tags" : "id",
             "give either 'id' (one tag at the board origin) or 'tags' (a list of "
             "{id, size_mm, pose}), not both and not neither");
  }
  if (map.has("id")) {
    if (default_size <= 0) map.fail("size_mm", "is missing (side of the tag's black square, mm)");
    AprilTagSpec tag;
    tag.id = map.integer("id");
    checkTagId(map, tag.id, codes, target.family);
    tag.size_mm = default_size;
    target.tags.push_back(tag);
    return;
  }
  parseTagList(map, codes, default_size, target);
}

int squareCount(const MapReader& map, std::string_view key) {
  const int n = map.integer(key);
  // Fewer than 3 squares leaves one line of inner corners: no pose from them.
  if (n < 3) map.fail(key, "is " + std::to_string(n) + ", expected at least 3 squares");
  if (n > 100) map.fail(key, "is " + std::to_string(n) + ", expected at most 100 squares");
  return n;
}

// A ChArUco board: squares_x x squares_y squares, markers in the white ones (target.hpp).
void parseCharuco(const MapReader& map, TargetSpec& target) {
  map.allowOnly({"type", "squares_x", "squares_y", "square_mm", "marker_mm", "dictionary"});
  const int squares_x = squareCount(map, "squares_x");
  const int squares_y = squareCount(map, "squares_y");
  target.cols = squares_x - 1;
  target.rows = squares_y - 1;
  target.spacing_mm = positiveLength(map, "square_mm");
  target.marker_mm = positiveLength(map, "marker_mm");
  if (target.marker_mm >= target.spacing_mm) {
    map.fail("marker_mm", "is " + yaml_read::numberText(target.marker_mm) +
                              ", expected less than square_mm (" +
                              yaml_read::numberText(target.spacing_mm) +
                              "): a marker sits inside a white square");
  }
  target.dictionary = map.text("dictionary");
  const std::optional<ArucoDictionary> dictionary = arucoDictionary(target.dictionary);
  if (!dictionary) {
    map.fail("dictionary",
             "is '" + target.dictionary + "', expected one of OpenCV's " + arucoDictionaryNames());
  }
  const int needed = charucoMarkerCount(target);
  if (dictionary->markers < needed) {
    map.fail("dictionary", "is " + target.dictionary + " with " +
                               std::to_string(dictionary->markers) + " markers, but a " +
                               std::to_string(squares_x) + " x " + std::to_string(squares_y) +
                               " board needs " + std::to_string(needed) +
                               "; choose a larger dictionary");
  }
}

}  // namespace

TargetSpec parseTarget(const YAML::Node& node, const std::string& file,
                       const std::string& key_prefix) {
  const MapReader map(node, file, key_prefix);
  const std::string type_name = map.text("type");
  const std::optional<TargetType> type = parseTargetType(type_name);
  if (!type) map.fail("type", "is '" + type_name + "', expected one of " + typeList());
  TargetSpec target;
  target.type = *type;
  switch (target.type) {
    case TargetType::kCirclesAsymmetric:
    case TargetType::kCirclesSymmetric: {
      map.allowOnly({"type", "rows", "cols", "spacing_mm", "diameter_mm"});
      target.rows = gridCount(map, "rows");
      target.cols = gridCount(map, "cols");
      target.spacing_mm = positiveLength(map, "spacing_mm");
      target.diameter_mm = positiveLength(map, "diameter_mm");
      if (target.diameter_mm >= target.spacing_mm) {
        map.fail("diameter_mm", "is " + yaml_read::numberText(target.diameter_mm) +
                                    ", expected less than spacing_mm (" +
                                    yaml_read::numberText(target.spacing_mm) +
                                    "): the circles would touch");
      }
      break;
    }
    case TargetType::kChessboard:
      map.allowOnly({"type", "rows", "cols", "spacing_mm"});
      target.rows = gridCount(map, "rows");
      target.cols = gridCount(map, "cols");
      target.spacing_mm = positiveLength(map, "spacing_mm");
      break;
    case TargetType::kAprilTag:
      parseAprilTags(map, target);
      break;
    case TargetType::kCharuco:
      parseCharuco(map, target);
      break;
  }
  return target;
}

TargetSpec loadTargetFile(const std::string& path) {
  const YAML::Node root =
      yaml_read::loadFile(path, "the target description, see README \"The dataset\"");
  return parseTarget(root, path, "");
}

}  // namespace pickcell::vision
