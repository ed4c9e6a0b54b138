// The strict YAML reader's messages on real files: a long value is echoed short and on one line,
// a binary file (an image) is named as such, and a key given twice is refused with both lines.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::io::yaml_read {
namespace {

using pickcell::testing::TempDir;

// The InputError a file gives when read as a mapping with keys a, b (nested: b.c, b.d).
InputError readError(const TempDir& dir, const std::string& name, const std::string& text) {
  dir.write(name, text);
  try {
    const MapReader map(loadFile((dir / name).string(), "the test settings"), name, "");
    map.allowOnly({"a", "b", "list"});
    if (map.has("b")) map.map("b").allowOnly({"c", "d"});
    if (map.has("list")) {
      for (std::size_t i = 0; i < map.get("list").size(); ++i) {
        MapReader(map.get("list")[i], name, "list[" + std::to_string(i) + "]");
      }
    }
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << name << " was read without an error";
  return InputError(name, 0, "", "");
}

TEST(YamlRead, ShownScalarIsShortAndOnOneLine) {
  EXPECT_EQ(shownScalar("eye_to_hand"), "'eye_to_hand'");
  EXPECT_EQ(shownScalar(""), "''");
  const std::string forty(40, 'x');
  EXPECT_EQ(shownScalar(forty), "'" + forty + "'");
  EXPECT_EQ(shownScalar(forty + "y"), "'" + forty + "...' (41 bytes)");
  EXPECT_EQ(shownScalar("first line\nsecond line"), "'first line...' (22 bytes on 2 lines)");
  EXPECT_EQ(shownScalar("a\tb"), "'a...' (3 bytes)");
  // Cut before a character, not inside its UTF-8 bytes: 39 x then a 2-byte e-acute.
  EXPECT_EQ(shownScalar(std::string(39, 'x') + "\xC3\xA9z"),
            "'" + std::string(39, 'x') + "...' (42 bytes)");
}

TEST(YamlRead, ACsvGivenAsYamlIsEchoedShortOnOneLine) {
  TempDir dir;
  std::string csv = "image,x,y,z,roll,pitch,yaw\n";
  for (int i = 0; i < 400; ++i) csv += "images/" + std::to_string(i) + ".png,500,0,300,180,0,0\n";
  const InputError e = readError(dir, "poses.csv", csv);
  const std::string message = e.what();
  // YAML folds the lines of a plain value into one (a newline becomes a space, the last goes).
  EXPECT_EQ(message, "poses.csv:1: the file is 'image,x,y,z,roll,pitch,yaw images/0.png,...' (" +
                         std::to_string(csv.size() - 1) + " bytes), expected a mapping of keys");
  EXPECT_EQ(message.find('\n'), std::string::npos);
}

TEST(YamlRead, ALongValueOfAKeyIsCut) {
  TempDir dir;
  const InputError e = readError(dir, "s.yaml", "a: 1\nb: " + std::string(5000, 'v') + "\n");
  EXPECT_EQ(std::string(e.what()), "s.yaml:2: key 'b': is '" + std::string(40, 'v') +
                                       "...' (5000 bytes), expected a mapping of keys");
}

TEST(YamlRead, AnImageOrBinaryFileIsNamedNotParsed) {
  TempDir dir;
  const std::string png("\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\x02\x80", 20);
  const auto message = [&](const std::string& name, const std::string& bytes) {
    dir.write(name, bytes);
    try {
      loadFile((dir / name).string(), "camera intrinsics");
    } catch (const InputError& e) {
      EXPECT_EQ(e.line(), 0) << e.what();
      return std::string(e.what()).substr((dir / name).string().size());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("worst-1.png", png),
            ": is a PNG image, not a YAML text file (expected camera intrinsics)");
  EXPECT_EQ(message("a.jpg", "\xFF\xD8\xFF\xE0\0\x10JFIF"),
            ": is a JPEG image, not a YAML text file (expected camera intrinsics)");
  EXPECT_EQ(message("data.bin", std::string("fx: 1\n\0\x01", 8)),
            ": is a binary file (a NUL byte at offset 6), not a YAML text file (expected camera "
            "intrinsics)");
  // Text stays text, with or without a UTF-8 byte order mark.
  EXPECT_EQ(message("ok.yaml", "\xEF\xBB\xBF" "fx: 1\n"), "no error");
}

TEST(YamlRead, AKeyGivenTwiceIsRefusedWithBothLines) {
  TempDir dir;
  InputError e = readError(dir, "camera.yaml", "a: 1\n# fx again\na: 2\n");
  EXPECT_EQ(std::string(e.what()),
            "camera.yaml:3: key 'a': is given twice (first at line 1), expected each key once");
  EXPECT_EQ(e.line(), 3);
  e = readError(dir, "nested.yaml", "a: 1\nb:\n  c: 1\n  d: 2\n  c: 3\n");
  EXPECT_EQ(e.key(), "b.c");
  EXPECT_EQ(e.line(), 5);
  EXPECT_NE(std::string(e.what()).find("first at line 3"), std::string::npos) << e.what();
  e = readError(dir, "flow.yaml", "list:\n  - {c: 1, c: 2}\n");
  EXPECT_EQ(e.key(), "list[0].c");
  // Keys that only look alike are different keys.
  dir.write("fine.yaml", "a: 1\nb: {c: 1, d: 1}\n");
  EXPECT_NO_THROW(MapReader(loadFile((dir / "fine.yaml").string(), "x"), "fine.yaml", ""));
}

// Every mapping in `node`, at any depth, read as a MapReader (which refuses a key given twice).
void readEveryMapping(const YAML::Node& node, const std::string& file, const std::string& path) {
  if (node.IsMap()) {
    const MapReader map(node, file, path);
    for (auto it = node.begin(); it != node.end(); ++it) {
      readEveryMapping(it->second, file, map.path(it->first.Scalar()));
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      readEveryMapping(node[i], file, path + "[" + std::to_string(i) + "]");
    }
  }
}

// The shipped configuration and the test data hold no key twice (they load under the rule).
TEST(YamlRead, EveryShippedYamlFileHasEachKeyOnce) {
  int files = 0;
  for (const char* folder : {"config", "tests/data"}) {
    const std::filesystem::path root = std::filesystem::path(PICKCELL_SOURCE_DIR) / folder;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(root)) {
      if (entry.path().extension() != ".yaml") continue;
      const std::string file = entry.path().string();
      try {
        readEveryMapping(loadFile(file, "a YAML file"), file, "");
      } catch (const InputError& e) {
        ADD_FAILURE() << e.what();
      }
      ++files;
    }
  }
  EXPECT_GE(files, 20);
}

}  // namespace
}  // namespace pickcell::io::yaml_read
