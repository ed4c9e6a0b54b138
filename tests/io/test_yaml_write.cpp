// The YAML writer: block and flow layout by depth, and that yaml-cpp reads back what it writes.
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "io/yaml_write.hpp"

namespace pickcell::io::yaml_write {
namespace {

Document sample() {
  Document doc = {{"format", "f-1"}, {"pose", {{"matrix", {1.0, 0.0}}, {"xyz", {{"x", 1.5}}}}}};
  doc["counts"] = {{"total", 5}, {"ok", true}};
  doc["empty"] = Document::object();
  doc["list"] = {1, 2};
  doc["samples"] = Document::array({{{"image", "a.png"}, {"rms", 0.25}}, {{"image", "b \"c\""}}});
  doc["nothing"] = Document::array();
  return doc;
}

TEST(YamlWrite, BlocksToTheGivenDepthThenFlow) {
  EXPECT_EQ(toYaml(sample(), 2),
            "format: \"f-1\"\n"
            "pose:\n"
            "  matrix: [1, 0]\n"
            "  xyz: {x: 1.5}\n"
            "counts:\n"
            "  total: 5\n"
            "  ok: true\n"
            "empty: {}\n"
            "list: [1, 2]\n"
            "samples:\n"
            "  - {image: \"a.png\", rms: 0.25}\n"
            "  - {image: \"b \\\"c\\\"\"}\n"
            "nothing: []\n");
  EXPECT_EQ(toYaml(sample(), 1),
            "format: \"f-1\"\n"
            "pose: {matrix: [1, 0], xyz: {x: 1.5}}\n"
            "counts: {total: 5, ok: true}\n"
            "empty: {}\n"
            "list: [1, 2]\n"
            "samples: [{image: \"a.png\", rms: 0.25}, {image: \"b \\\"c\\\"\"}]\n"
            "nothing: []\n");
}

TEST(YamlWrite, ListsOfMapsAndListsAsBlocks) {
  const Document doc = Document::array({{{"a", 1}, {"b", {{"c", 2}}}}, {{3, 4}, {5}}, 6});
  EXPECT_EQ(toYaml(doc, 3),
            "- a: 1\n"
            "  b:\n"
            "    c: 2\n"
            "- \n"
            "  - [3, 4]\n"
            "  - [5]\n"
            "- 6\n");
  EXPECT_EQ(toYaml(Document(2.5), 2), "2.5\n");
  EXPECT_EQ(toYaml(Document::object(), 2), "{}\n");
}

TEST(YamlWrite, YamlCppReadsBackTheValues) {
  Document doc = sample();
  doc["text"] = "tab\tnew\nline \\ caf\xC3\xA9 \x01 # not a comment: [x]";
  doc["bad"] = "bad\xFFutf8";
  doc["nan"] = std::numeric_limits<double>::quiet_NaN();
  doc["tiny"] = 5e-324;
  const YAML::Node node = YAML::Load(toYaml(doc, 2));
  EXPECT_EQ(node["format"].as<std::string>(), "f-1");
  EXPECT_EQ(node["pose"]["matrix"][0].as<double>(), 1.0);
  EXPECT_EQ(node["pose"]["xyz"]["x"].as<double>(), 1.5);
  EXPECT_EQ(node["counts"]["total"].as<int>(), 5);
  EXPECT_TRUE(node["counts"]["ok"].as<bool>());
  EXPECT_EQ(node["samples"][1]["image"].as<std::string>(), "b \"c\"");
  EXPECT_EQ(node["text"].as<std::string>(), doc["text"].get<std::string>());
  EXPECT_EQ(node["bad"].as<std::string>(), "bad\xEF\xBF\xBDutf8");
  EXPECT_TRUE(node["nan"].IsNull());
  EXPECT_EQ(node["tiny"].as<double>(), 5e-324);
}

}  // namespace
}  // namespace pickcell::io::yaml_write
