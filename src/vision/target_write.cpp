// target.yaml from a TargetSpec: the one writer (capture sets, synthetic datasets), the inverse of
// parseTarget() in target_yaml.cpp.
#include <string>

#include "io/json_write.hpp"
#include "io/yaml_write.hpp"
#include "vision/target.hpp"

namespace pickcell::vision {
namespace {

using io::Document;

Document tagList(const TargetSpec& target) {
  Document tags = Document::array();
  for (const auto& tag : target.tags) {
    Document matrix = Document::array();
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) matrix.push_back(tag.board_T_tag.matrix()(r, c));
    }
    tags.push_back({{"id", tag.id}, {"size_mm", tag.size_mm}, {"matrix", std::move(matrix)}});
  }
  return tags;
}

Document targetDocument(const TargetSpec& target) {
  Document doc{{"type", std::string(targetTypeName(target.type))}};
  switch (target.type) {
    case TargetType::kAprilTag:
      doc["family"] = target.family;
      doc["tags"] = tagList(target);
      break;
    case TargetType::kCharuco:  // squares, not inner corners (target.hpp)
      doc["squares_x"] = target.cols + 1;
      doc["squares_y"] = target.rows + 1;
      doc["square_mm"] = target.spacing_mm;
      doc["marker_mm"] = target.marker_mm;
      doc["dictionary"] = target.dictionary;
      break;
    default:
      doc["rows"] = target.rows;
      doc["cols"] = target.cols;
      doc["spacing_mm"] = target.spacing_mm;
      if (target.type != TargetType::kChessboard) doc["diameter_mm"] = target.diameter_mm;
      break;
  }
  return doc;
}

}  // namespace

std::string targetYaml(const TargetSpec& target) {
  return io::yaml_write::toYaml(targetDocument(target), 2);
}

}  // namespace pickcell::vision
