// The calibrate summary: table columns that stay apart whatever the values (a sigma of 12345.6,
// NaN), and the lost-views line that says how many images were not detected and why.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "calibration/report.hpp"

namespace pickcell::calibration {
namespace {

SampleRecord used(const std::string& image, double rms, double sigma) {
  SampleRecord s;
  s.image = image;
  s.rms_px = rms;
  s.max_px = 2 * rms;
  s.correction_mm = 0.123;
  s.correction_deg = 0.0635;
  s.error_sigma = sigma;
  return s;
}

SampleRecord rejected(const std::string& image, const std::string& reason) {
  SampleRecord s;
  s.image = image;
  s.status = SampleStatus::kRejected;
  s.reason = reason;
  return s;
}

CalibrationRecord record(std::vector<SampleRecord> samples) {
  CalibrationRecord r;
  r.samples = std::move(samples);
  r.total = static_cast<int>(r.samples.size());
  for (const auto& s : r.samples) r.detected += s.status == SampleStatus::kRejected ? 0 : 1;
  r.used = r.detected;
  return r;
}

// The table's lines, from its heading on.
std::vector<std::string> tableLines(const std::string& summary) {
  std::vector<std::string> lines;
  std::istringstream in(summary.substr(summary.find("\n  image ") + 1));
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

TEST(CalibrationSummary, ColumnsStayApartAndAligned) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const CalibrationRecord r = record({used("a.png", 0.1, 1.2), used("b.png", 0.2, 12345.6),
                                      used("c.png", nan, nan), used("d.png", 123456.789, 2356.22)});
  const std::vector<std::string> lines = tableLines(report::calibrationSummary(r));
  ASSERT_EQ(lines.size(), 5u);
  const std::vector<std::string> heading = words(lines[0]);
  ASSERT_EQ(heading.size(), 7u);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = words(lines[i]);
    ASSERT_EQ(cells.size(), 7u) << lines[i];  // image, status and five numbers, none merged
    // Right-aligned under their headings: every number ends where its heading ends.
    std::size_t from = 0;
    for (std::size_t c = 2; c < 7; ++c) {
      const std::size_t head_end = lines[0].find(heading[c], from) + heading[c].size();
      from = head_end;
      const std::size_t cell_end = lines[i].find(' ' + cells[c], lines[i].find(cells[c - 1])) +
                                   1 + cells[c].size();
      EXPECT_EQ(cell_end, head_end) << lines[i];
    }
  }
  EXPECT_NE(lines[2].find("12345.60"), std::string::npos) << lines[2];
  EXPECT_EQ(words(lines[3])[2], "-");  // NaN
  EXPECT_EQ(words(lines[3])[6], "-");
}

TEST(CalibrationSummary, SaysHowManyImagesWereLostAndWhy) {
  std::vector<SampleRecord> samples;
  for (int i = 0; i < 11; ++i) samples.push_back(used("u" + std::to_string(i) + ".png", 0.1, 1));
  for (int i = 0; i < 12; ++i) {
    samples.push_back(rejected("r" + std::to_string(i) + ".png",
                               "target not found: no 9 x 6 chessboard in the image; " +
                                   std::to_string(40 + i) + " corners seen"));
  }
  for (int i = 0; i < 5; ++i) {
    samples.push_back(rejected("m" + std::to_string(i) + ".png",
                               "ambiguous point order (board x axis " + std::to_string(80 + i) +
                                   " deg from image right)"));
  }
  const std::string summary = report::calibrationSummary(record(samples));
  EXPECT_NE(summary.find("NOT USED         17 of 28 images (61 %) were not detected; the result "
                         "rests on the other 11:\n"),
            std::string::npos)
      << summary;
  EXPECT_NE(summary.find("  12 x target not found: no 9 x 6 chessboard in the image\n"),
            std::string::npos)
      << summary;
  EXPECT_NE(summary.find("   5 x ambiguous point order\n"), std::string::npos) << summary;
  // Before the poses, where it is read.
  EXPECT_LT(summary.find("NOT USED"), summary.find("base_T_camera"));
}

TEST(CalibrationSummary, AFewLostImagesAreOnlyInTheTable) {
  std::vector<SampleRecord> samples;
  for (int i = 0; i < 9; ++i) samples.push_back(used("u" + std::to_string(i) + ".png", 0.1, 1));
  samples.push_back(rejected("r.png", "target not found"));
  const std::string summary = report::calibrationSummary(record(samples));
  EXPECT_EQ(summary.find("NOT USED"), std::string::npos) << summary;  // 10 % < 20 %
  EXPECT_NE(summary.find("r.png   rejected  target not found"), std::string::npos) << summary;
  samples.push_back(rejected("s.png", "a"));
  samples.push_back(rejected("t.png", "b"));
  samples.push_back(rejected("v.png", "c"));
  samples.push_back(rejected("w.png", "d"));
  const std::string many = report::calibrationSummary(record(samples));
  EXPECT_NE(many.find("5 of 14 images (36 %)"), std::string::npos) << many;
  EXPECT_NE(many.find("   2 x other reasons"), std::string::npos) << many;
}

}  // namespace
}  // namespace pickcell::calibration
