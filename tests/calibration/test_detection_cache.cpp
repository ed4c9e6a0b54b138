// The detections file: FNV-1a's published values, an exact round trip, reuse by content in
// detectAll() on rendered images (all reused, one changed image detected again, a changed target
// detected again with a note, not a warning), and files that must never be trusted.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibration/dataset.hpp"
#include "calibration/detection_cache.hpp"
#include "calibration/pipeline.hpp"
#include "sim/synth_cell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

class DetectionCacheTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("pickcell-detcache");
    sim::SceneConfig config;
    config.calibration_samples = 6;
    config.validation_samples = 0;
    config.outliers = 0;
    config.seed = 3;
    sim::setImageSize(config, 640, 480);
    sim::writeDataset(sim::generateCell(config), dir_->path());
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path set() { return dir_->path() / "calibration"; }
  static Dataset dataset() { return loadDataset(set()); }
  static DetectionKey key(const Dataset& d) { return detectionKey(d, vision::DetectorOptions{}); }

  static TempDir* dir_;
};
TempDir* DetectionCacheTest::dir_ = nullptr;

TEST(Fnv1a64, PublishedValues) {
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ull);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cull);
  EXPECT_EQ(fnv1a64("foobar"), 0x85944171f73967e8ull);
  EXPECT_EQ(hexText(0xaf63dc4c8601ec8cull), "af63dc4c8601ec8c");
  EXPECT_EQ(hexText(1), "0000000000000001");
}

TEST_F(DetectionCacheTest, SecondRunReusesEveryDetectionExactly) {
  const Dataset d = dataset();
  DetectionCache cache{key(d), {}};
  const DetectionRun first = detectAll(d, std::nullopt, "", nullptr, 1, &cache);
  EXPECT_EQ(first.reused, 0);
  ASSERT_EQ(cache.images.size(), d.entries.size());
  const fs::path file = dir_->path() / "cal.detections.json";
  writeDetectionCache(file, cache);

  std::string note, warning;
  DetectionCache read = readDetectionCache(file, key(d), d.target.pointCount(), &note, &warning);
  EXPECT_EQ(note, "");
  EXPECT_EQ(warning, "");
  ASSERT_EQ(read.images.size(), d.entries.size());
  const DetectionRun second = detectAll(d, std::nullopt, "", nullptr, 1, &read);
  EXPECT_EQ(second.reused, static_cast<int>(d.entries.size()));
  EXPECT_EQ(second.size.width, 640);
  for (std::size_t i = 0; i < d.entries.size(); ++i) {
    ASSERT_EQ(second.detections[i].found, first.detections[i].found) << i;
    EXPECT_EQ(second.detections[i].object_indices, first.detections[i].object_indices);
    ASSERT_EQ(second.detections[i].image_points.size(), first.detections[i].image_points.size());
    for (std::size_t k = 0; k < first.detections[i].image_points.size(); ++k) {
      // Bit for bit: the file keeps the shortest text that reads back as the same double.
      EXPECT_EQ(second.detections[i].image_points[k], first.detections[i].image_points[k]);
    }
  }
}

TEST_F(DetectionCacheTest, AChangedImageIsDetectedAgainAndOnlyIt) {
  TempDir copy;
  fs::copy(set(), copy.path() / "set", fs::copy_options::recursive);
  Dataset d = loadDataset(copy.path() / "set");
  DetectionCache cache{key(d), {}};
  detectAll(d, std::nullopt, "", nullptr, 1, &cache);
  // One grey level changed in one pixel of image 2: other bytes, same size.
  cv::Mat image = cv::imread(d.entries[2].image.string(), cv::IMREAD_UNCHANGED);
  image.at<std::uint8_t>(0, 0) ^= 1;
  ASSERT_TRUE(cv::imwrite(d.entries[2].image.string(), image));
  const DetectionRun run = detectAll(d, std::nullopt, "", nullptr, 1, &cache);
  EXPECT_EQ(run.reused, static_cast<int>(d.entries.size()) - 1);
  EXPECT_TRUE(run.detections[2].found);
}

TEST_F(DetectionCacheTest, AnotherTargetOrDetectorStartsAfresh) {
  const Dataset d = dataset();
  DetectionCache cache{key(d), {}};
  detectAll(d, std::nullopt, "", nullptr, 1, &cache);
  const fs::path file = dir_->path() / "other.detections.json";
  writeDetectionCache(file, cache);
  DetectionKey other_target = key(d);
  other_target.target_hash = hexText(fnv1a64("another board"));
  std::string note, warning;
  EXPECT_TRUE(readDetectionCache(file, other_target, d.target.pointCount(), &note, &warning)
                  .images.empty());
  EXPECT_EQ(note, "target.yaml changed since " + file.string() + " was written: detecting afresh");
  EXPECT_EQ(warning, "");
  vision::DetectorOptions options;
  options.pyramid_levels = 0;
  note.clear();
  EXPECT_TRUE(readDetectionCache(file, detectionKey(d, options), d.target.pointCount(), &note,
                                 &warning)
                  .images.empty());
  EXPECT_EQ(note, "the detector (its settings or the pickcell build) changed since " +
                      file.string() + " was written: detecting afresh");
}

// An edited target.yaml (fewer rows: the file's entries name points the target no longer has)
// and a file from before the target was recorded are notes, not the damaged-file warning.
TEST_F(DetectionCacheTest, AnEditedTargetOrAnOldFileIsANoteNotAWarning) {
  TempDir copy;
  fs::copy(set(), copy.path() / "set", fs::copy_options::recursive);
  const Dataset before = loadDataset(copy.path() / "set");
  DetectionCache cache{key(before), {}};
  detectAll(before, std::nullopt, "", nullptr, 1, &cache);
  const fs::path file = copy.path() / "calibration.detections.json";
  writeDetectionCache(file, cache);

  const fs::path target = copy.path() / "set" / "target.yaml";
  std::ostringstream read;
  read << std::ifstream(target).rdbuf();
  std::string text = read.str();
  ASSERT_NE(text.find("rows: 9"), std::string::npos) << text;
  text.replace(text.find("rows: 9"), 7, "rows: 5");
  std::ofstream(target, std::ios::binary) << text;
  const Dataset after = loadDataset(copy.path() / "set");
  ASSERT_LT(after.target.pointCount(), before.target.pointCount());
  std::string note, warning;
  EXPECT_TRUE(readDetectionCache(file, key(after), after.target.pointCount(), &note, &warning)
                  .images.empty());
  EXPECT_EQ(warning, "");
  EXPECT_EQ(note, "target.yaml changed since " + file.string() + " was written: detecting afresh");

  nlohmann::json old = nlohmann::json::parse(detectionCacheJson(cache));
  ASSERT_EQ(old.erase("target_hash"), 1u);
  std::ofstream(file, std::ios::binary) << old.dump();
  note.clear();
  EXPECT_TRUE(readDetectionCache(file, key(before), before.target.pointCount(), &note, &warning)
                  .images.empty());
  EXPECT_EQ(warning, "");
  EXPECT_EQ(note, file.string() +
                      " does not say which target.yaml it was made for (an older pickcell wrote "
                      "it): detecting afresh");
}

TEST_F(DetectionCacheTest, CorruptFilesAreIgnoredWithAWarning) {
  const Dataset d = dataset();
  DetectionCache cache{key(d), {}};
  detectAll(d, std::nullopt, "", nullptr, 1, &cache);
  const std::string good = detectionCacheJson(cache);
  const fs::path file = dir_->path() / "bad.detections.json";
  const auto expectIgnored = [&](const std::string& text, const std::string& why) {
    std::ofstream(file, std::ios::binary) << text;
    std::string note, warning;
    EXPECT_TRUE(readDetectionCache(file, key(d), d.target.pointCount(), &note, &warning)
                    .images.empty())
        << why;
    EXPECT_NE(warning.find("ignoring " + file.string()), std::string::npos) << why;
    EXPECT_NE(warning.find(why), std::string::npos) << warning;
  };
  expectIgnored(good.substr(0, good.size() / 2), "parse");
  expectIgnored("{\"format\": \"something else\"}", "format is not pickcell-detections-1");
  std::string wrong_index = good;
  const std::size_t at = wrong_index.find("\"object_indices\": [") + 19;
  wrong_index.insert(at, "9999");  // [0, 1, ... becomes [99990, 1, ...
  expectIgnored(wrong_index, "object index 9999");
  std::string bad_hash = good;
  bad_hash.replace(bad_hash.find("\"fnv1a64\": \"") + 12, 2, "zz");
  expectIgnored(bad_hash, "is not 16 hex digits");
  // Absent: nothing to say.
  std::string note, warning;
  EXPECT_TRUE(readDetectionCache(dir_->path() / "none.json", key(d), 1, &note, &warning)
                  .images.empty());
  EXPECT_EQ(note + warning, "");
}

TEST(DetectionCachePath, ReplacesTheExtension) {
  EXPECT_EQ(detectionCachePath("set/calibration.yaml"), fs::path("set/calibration.detections.json"));
  EXPECT_EQ(detectionCachePath("/tmp/cal"), fs::path("/tmp/cal.detections.json"));
}

}  // namespace
}  // namespace pickcell::calibration
